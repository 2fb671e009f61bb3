"""The gain network of Spike-Kal: direct-current input neurons (the coded state
components, then a bias neuron), one output neuron per gain element that is not
structurally zero, one fully connected layer between them, its eligibility and the
decoder. The tick sequence is the firmware's: ``nfu.tick``, ``nfu.prop``, and while
learning ``nfu.elig``."""
from __future__ import annotations

import numpy as np

from spikekal.models.config import NetworkConfig
from spikekal.models.snn.decoder import Decoder
from spikekal.models.snn.inputs import EvidenceCoder, InputCoder
from spikekal.models.snn.lif import Population
from spikekal.models.snn.plasticity import Eligibility, reward_update


def connectivity(cfg: NetworkConfig) -> np.ndarray:
    """Which input reaches which output (n_out x n_in, the bias neuron last): every state
    input reaches every output, an evidence input of observation channel j the outputs of
    column j of K, the bias neuron every output but the odd ones (which have no
    constant)."""
    elements = np.array(cfg.gain_elements, dtype=int)
    mask = np.ones((len(elements), cfg.n_inputs), dtype=bool)
    mask[np.isin(elements, cfg.odd_elements), cfg.n_inputs - 1] = False
    if cfg.n_evidence:
        channel = EvidenceCoder(cfg).channel
        mask[:, evidence_columns(cfg)] = elements[:, None] % cfg.n_obs == channel[None, :]
    return mask


def evidence_columns(cfg: NetworkConfig) -> slice:
    """The evidence inputs' columns of the weight matrix."""
    first = len(cfg.state_inputs)
    return slice(first, first + cfg.n_evidence)


class GainNetwork:
    """Maps the prior xh to the flat gain vector (row-major n x m) in T ticks."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        n_in, n_out = cfg.n_inputs, cfg.n_outputs
        self.elements = np.array(cfg.gain_elements, dtype=int)
        self.odd = np.isin(self.elements, cfg.odd_elements)
        self.pop = Population(n_in + n_out, cfg.k_mem, cfg.k_cur, cfg.k_trace, cfg.k_dec,
                              cfg.v_th, cfg.v_sat)
        self.pre, self.post = slice(0, n_in), slice(n_in, n_in + n_out)
        self.reach = connectivity(cfg)
        self.plastic = self.reach.astype(float)
        self.weights = np.full((n_out, n_in), cfg.w_init)
        self.weights[:, n_in - 1] = cfg.w_bias
        self.ev = evidence_columns(cfg)
        self.weights[:, self.ev] = cfg.w_evidence
        self.weights *= self.plastic
        if not cfg.evidence_plastic:
            self.plastic[:, self.ev] = 0.0
        self.elig = Eligibility(n_out, n_in, cfg.k_elig, cfg.a_plus, cfg.a_minus)
        self.decoder = Decoder(n_out, cfg.k_dec, self.odd)
        self.coder = InputCoder(cfg)
        self.pop.bias[n_in - 1] = cfg.bias_drive
        self.parity = np.ones(n_out)
        self.counts = np.zeros(n_in + n_out)   # spikes per neuron in the last step

    def run(self, xh: np.ndarray, learn: bool, evidence: np.ndarray | None = None) -> np.ndarray:
        """T ticks with the coded prior (and the evidence drives, if the network has
        evidence inputs) as input current; returns the flat gain (n*m)."""
        pop, pre, post, w = self.pop, self.pre, self.post, self.weights
        pop.bias[:self.coder.size] = self.coder.drives(xh)
        if evidence is not None:
            pop.bias[self.ev] = evidence
        self.counts[:] = 0.0
        for _ in range(self.cfg.ticks):
            s = pop.tick()
            self.counts += s
            pop.propagate(w, pre, post)
            if learn:
                self.elig.advance(s[pre], pop.tr[pre], s[post], pop.tr[post])
        self.parity = self.coder.parities(xh)
        return self.flat(self.decoder.gain(pop.dec[post], self.parity))

    def flat(self, values: np.ndarray) -> np.ndarray:
        """Per-output values placed at their gain elements of the flat n*m vector."""
        out = np.zeros(self.cfg.n_state * self.cfg.n_obs)
        out[self.elements] = values
        return out

    def network_part(self) -> np.ndarray:
        """The network's share of each gain element (flat, applied frame): p_j a_j r_j."""
        return self.flat(self.parity * self.decoder.network_part(self.pop.dec[self.post]))

    def evidence_rates(self) -> np.ndarray:
        """The evidence inputs' low-passed rates (their decoder traces, spikes per tick):
        the regressors of the adaptation's evidence coefficients."""
        return self.pop.dec[self.ev] * self.decoder.scale

    def reinforce(self, reward: np.ndarray) -> None:
        """R-STDP with a per-output-neuron reward (in the parity frame)."""
        cfg = self.cfg
        reward_update(self.weights, self.elig.e, reward, cfg.k_lr_w, cfg.w_min, cfg.w_max,
                      self.plastic)
