"""Power-of-two decay: the arithmetic every SNN state follows.

The float model decays by the factor ``1 - 2^-k``. The integer form the hardware uses
is ``spikekal.nfu.arith.leak`` (the one definition of the rounding): the product
truncated towards zero, ``x - ceil(x / 2^k)`` for x > 0. Plain ``x -= x >> k`` would
stall at 2^k - 1 for positive x; truncating towards zero decays both signs to exactly
0 and stays within one LSB per step of the float decay (docs/decisions.md).
"""
from __future__ import annotations


def leak_factor(k: int) -> float:
    """Per-tick retention ``1 - 2^-k`` of a decay with shift k."""
    return 1.0 - 2.0 ** -k
