"""The neurons of one gain network: n_in direct-current input neurons followed by n_out
LIF neurons behind current-based synapses (paper eq. 6-7), one update per tick.

All neurons share one membrane and one current register file, as in the NFU's neuron
memory. Per tick:
  input neurons   ``i = drive`` (direct current, held over the filter step)
  output neurons  ``i = sat(i - i 2^-k_cur + W s_in)`` (spikes of the input neurons
                  from the previous tick)
  every neuron    ``v = sat(v - v 2^-k_mem + i)``; ``v >= v_th`` spikes and sets ``v = v_reset``.
The one-tick synaptic delay keeps the layers independent within a tick (the NFU
advances neurons, then propagates the spike mask).
"""
from __future__ import annotations

import numpy as np

from spikekal.snn.arith import leak_factor


class LIFPopulation:
    """Membrane ``v`` and current ``i`` of n_in input then n_out output neurons."""

    def __init__(self, n_in: int, n_out: int, k_mem: int, k_cur: int,
                 v_th: float, v_reset: float, v_sat: float):
        self.n_in, self.n_out = n_in, n_out
        size = n_in + n_out
        self.keep_mem = leak_factor(k_mem)
        self.keep_cur = np.concatenate([np.ones(n_in), np.full(n_out, leak_factor(k_cur))])
        self.v_th, self.v_reset, self.v_sat = v_th, v_reset, v_sat
        self.v = np.zeros(size)
        self.i = np.zeros(size)
        self.spikes = np.zeros(size, dtype=bool)   # spike mask of the last tick

    def inject(self, drive: np.ndarray):
        """Set the direct current of the input neurons."""
        self.i[:self.n_in] = drive

    def tick(self, weights: np.ndarray) -> np.ndarray:
        """Propagate the last tick's input spikes through ``weights`` (n_out x n_in) into
        the output currents, advance every neuron one tick; returns the new spike mask."""
        i, v = self.i, self.v
        i *= self.keep_cur
        i[self.n_in:] += weights @ self.spikes[:self.n_in]
        np.minimum(i, self.v_sat, out=i)
        np.maximum(i, -self.v_sat, out=i)
        v *= self.keep_mem
        v += i
        np.minimum(v, self.v_sat, out=v)
        np.maximum(v, -self.v_sat, out=v)
        spikes = v >= self.v_th
        v[spikes] = self.v_reset
        self.spikes = spikes
        return spikes
