"""Where each neuron and synapse lives in the NFU's LANES memory banks.

Neuron n is in bank n % LANES, row n // LANES, so LANES consecutive neurons from
any base sit in distinct banks. Synapse (row, col) is stored skewed, in bank
(row + col) % LANES at address row * (syn_cols / LANES) + col // LANES, so that both
LANES consecutive columns of one row (nfu.prop, nfu.elig) and LANES consecutive
rows of one column (nfu.reward) sit in distinct banks.
"""
from __future__ import annotations


def neuron_rows(neurons: int, lanes: int) -> int:
    """Depth of each neuron bank."""
    return -(-neurons // lanes)


def neuron_place(neuron: int, lanes: int) -> tuple[int, int]:
    """(bank, row) of a neuron."""
    return neuron % lanes, neuron // lanes


def synapse_place(row: int, col: int, syn_cols: int, lanes: int) -> tuple[int, int]:
    """(bank, address) of synapse (row, col)."""
    return (row + col) % lanes, row * (syn_cols // lanes) + col // lanes
