"""The gain network of Spike-Kal: n+m direct-current input neurons, n*m output neurons
behind current-based synapses, eligibility traces and one decoder per output neuron."""
from __future__ import annotations

import numpy as np

from spikekal.config import NetworkConfig
from spikekal.snn.decoder import Decoder
from spikekal.snn.lif import LIFPopulation
from spikekal.snn.plasticity import Eligibility, reward_update


class GainNetwork:
    """Maps the feature vector (dx, dy) to the gain vector K (row-major n x m) in T ticks."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        n_in, n_out = cfg.n_inputs, cfg.n_outputs
        self.neurons = LIFPopulation(n_in, n_out, cfg.k_mem, cfg.k_cur, cfg.v_th,
                                     cfg.v_reset, cfg.v_sat)
        self.weights = np.full((n_out, n_in), cfg.w_init)
        self.elig = Eligibility(n_out, n_in, cfg.ticks, cfg.k_trace, cfg.k_elig,
                                cfg.k_stdp_plus, cfg.k_stdp_minus)
        self.decoder = Decoder(n_out, cfg.ticks, cfg.k_dec, cfg.a_max)
        self.input_shift = tuple(cfg.input_shift)
        self.input_scale = 2.0 ** np.asarray(self.input_shift, dtype=float)
        self._spikes = np.zeros((cfg.ticks, n_in + n_out))
        self.counts = np.zeros(n_in + n_out)     # spikes per neuron in the last step

    def set_input_shift(self, shifts):
        """Replace the input scaling (calibration at the end of the teacher's transient)."""
        self.input_shift = tuple(int(s) for s in shifts)
        self.input_scale = 2.0 ** np.asarray(self.input_shift, dtype=float)

    def encode(self, features: np.ndarray) -> np.ndarray:
        """Direct-current drive: the scaled magnitude of each feature, saturated."""
        return np.minimum(np.abs(features) * self.input_scale, self.cfg.drive_max)

    def run(self, features: np.ndarray, learn: bool) -> np.ndarray:
        """Run T ticks with the features held as input current; returns K (flat).
        With ``learn`` the traces and eligibilities advance too."""
        pop, w, rec = self.neurons, self.weights, self._spikes
        pop.inject(self.encode(features))
        for t in range(self.cfg.ticks):
            rec[t] = pop.tick(w)
        n_in = self.cfg.n_inputs
        self.counts = rec.sum(axis=0)
        self.decoder.advance(rec[:, n_in:])
        if learn:
            self.elig.advance(rec[:, :n_in], rec[:, n_in:])
        return self.decoder.gain()

    def reinforce(self, reward: np.ndarray, k_lr: int):
        """Apply a per-output-neuron reward to the incoming weights (R-STDP)."""
        reward_update(self.weights, self.elig.e, reward, k_lr, self.cfg.w_min, self.cfg.w_max)
