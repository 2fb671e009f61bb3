"""Decoder of the output layer: a non-spiking leaky integrator per output neuron and the
affine read-out ``K_j = a_j r_j + c_j`` (r_j the integrator in spikes per tick), trained
by LMS."""
from __future__ import annotations

import numpy as np

from spikekal.snn.arith import leak_factor


class Decoder:
    """Per tick ``d = d (1 - 2^-k_dec) + s``; rate ``r = d 2^-k_dec``; ``K = a r + c``,
    ``|a| <= a_max``."""

    def __init__(self, size: int, ticks: int, k_dec: int, a_max: float):
        keep = leak_factor(k_dec)
        self.step_weight = keep ** np.arange(ticks - 1, -1, -1)  # tick t's weight at step end
        self.step_keep = keep ** ticks
        self.scale = 2.0 ** -k_dec
        self.a_max = a_max
        self.d = np.zeros(size)
        self.a = np.zeros(size)
        self.c = np.zeros(size)

    def advance(self, spikes: np.ndarray):
        """Integrate one filter step's spike masks (T x size)."""
        self.d = self.step_keep * self.d + self.step_weight @ spikes

    def rate(self) -> np.ndarray:
        return self.d * self.scale

    def gain(self) -> np.ndarray:
        """``K_j = a_j * r_j + c_j`` for every output neuron."""
        return self.a * self.rate() + self.c

    def lms(self, error: np.ndarray, k_c: int, k_a: int):
        """LMS step towards a target gain: ``c += 2^-k_c err``, ``a += 2^-k_a err r``."""
        self.c += (2.0 ** -k_c) * error
        self.a += (2.0 ** -k_a) * error * self.rate()
        np.clip(self.a, -self.a_max, self.a_max, out=self.a)
