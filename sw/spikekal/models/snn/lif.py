"""A population of integrate-and-fire neurons as the NFU advances them (``nfu.tick``).

Per tick, for every neuron (float mirror of the NFU's integer rule, V_REST = V_RESET = 0):
  ``i = i (1 - 2^-k_cur)``                          synaptic current decays first
  ``v = sat(v (1 - 2^-k_mem) + i + bias)``          bias: the direct (injected) current
  spike where ``v >= v_th``, then ``v -= v_th``     reset by subtraction
  ``tr = tr (1 - 2^-k_trace) + s``, ``dec = dec (1 - 2^-k_dec) + s``
Reset by subtraction keeps the charge above threshold, so over many ticks the spike
count is the integral of the drive divided by v_th: a linear rate code (docs/decisions.md).
``propagate`` then adds a layer's weights of the spiking inputs to the output currents
(``nfu.prop``): an input spike reaches its outputs' membranes from the next tick on.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.snn.arith import leak_factor


class Population:
    """Membrane, current, direct drive, STDP trace and decoder trace of every neuron."""

    def __init__(self, size: int, k_mem: int, k_cur: int, k_trace: int, k_dec: int,
                 v_th: float, v_sat: float):
        self.keep_mem, self.keep_cur = leak_factor(k_mem), leak_factor(k_cur)
        self.keep_trace, self.keep_dec = leak_factor(k_trace), leak_factor(k_dec)
        self.v_th, self.v_sat = v_th, v_sat
        self.v = np.zeros(size)
        self.i = np.zeros(size)
        self.bias = np.zeros(size)
        self.tr = np.zeros(size)
        self.dec = np.zeros(size)
        self.spikes = np.zeros(size)          # 1.0 where the neuron spiked at the last tick

    def tick(self) -> np.ndarray:
        """Advance every neuron one tick; returns the spike mask (as 0.0 / 1.0)."""
        i, v, lim = self.i, self.v, self.v_sat
        i *= self.keep_cur
        v *= self.keep_mem
        v += i
        v += self.bias
        np.clip(v, -lim, lim, out=v)
        s = self.spikes
        np.greater_equal(v, self.v_th, out=s, casting="unsafe")
        v -= self.v_th * s
        self.tr *= self.keep_trace
        self.tr += s
        self.dec *= self.keep_dec
        self.dec += s
        return s

    def propagate(self, weights: np.ndarray, pre: slice, post: slice) -> None:
        """``i[post] += weights @ s[pre]``, saturated (weights: post x pre)."""
        i = self.i[post]
        i += weights @ self.spikes[pre]
        np.clip(i, -self.v_sat, self.v_sat, out=i)
