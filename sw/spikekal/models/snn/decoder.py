"""The decoder: the affine read-out of the output neurons' decoder traces.

``K_j = p_j (a_j r_j + c_j)`` with ``r_j = dec_j 2^-k_dec`` (spikes per tick, the NFU's
decoder trace scaled), ``a_j`` a fixed power of two (set once the teacher has settled,
so the rate spans about twice the element's own size), ``c_j`` the learnt constant and
``p_j`` the parity: 1, or sign(x_c) for an element that is odd under the model's
symmetry, which has no constant (c_j = 0).
"""
from __future__ import annotations

import numpy as np


def readout_slope(gain: np.ndarray, odd: np.ndarray) -> np.ndarray:
    """a_j = the power of two at or above |K_j| (2 |K_j| if odd); 0 where K_j is 0."""
    size = np.abs(np.asarray(gain, dtype=float)) * np.where(odd, 2.0, 1.0)
    return np.where(size > 0, 2.0 ** np.ceil(np.log2(np.maximum(size, 1e-300))), 0.0)


class Decoder:
    """Read-out slopes, constants and parities of the output neurons."""

    def __init__(self, size: int, k_dec: int, odd: np.ndarray):
        self.scale = 2.0 ** -k_dec
        self.odd = np.asarray(odd, dtype=bool)
        self.a = np.zeros(size)
        self.c = np.zeros(size)

    def network_part(self, dec: np.ndarray) -> np.ndarray:
        """``a_j r_j``: the network's share in the parity frame."""
        return self.a * (dec * self.scale)

    def gain(self, dec: np.ndarray, parity: np.ndarray) -> np.ndarray:
        """``p_j (a_j r_j + c_j)`` for every output neuron."""
        return parity * (self.network_part(dec) + self.c)

    def set_slope(self, gain: np.ndarray, dec: np.ndarray) -> None:
        """Fix a_j from a size of the teacher's gain; c_j absorbs the change so K stays the same."""
        before = self.network_part(dec)
        self.a = readout_slope(gain, self.odd)
        self.c += (before - self.network_part(dec)) * ~self.odd
