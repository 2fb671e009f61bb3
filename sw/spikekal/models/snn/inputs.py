"""What drives the input neurons of Spike-Kal's network, per step: the coded state
components (in the frame of the model's sign symmetry the push-pull pair of x_c is
|x_c|), scaled by the range the model reaches and saturated below one spike per tick;
and the read-out parity of each output (sign(x_c) for an element odd under the symmetry,
1 otherwise). The network and the one-multiply rival
(``spikekal.models.filters.one_multiply``) both read their inputs here, so the rival
sees exactly what the network sees. The bias neuron's constant drive is the network's own
(``bias_drive``)."""
from __future__ import annotations

import numpy as np

from spikekal.models.config import EVIDENCE_KINDS, NetworkConfig
from spikekal.models.snn.pem import pow2_reciprocal


class InputCoder:
    """The direct-current drive of the state input neurons, and the outputs' parities."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        self.components = list(cfg.state_inputs)
        self.scale = cfg.drive_max / np.asarray(cfg.input_range, dtype=float)
        elements = np.array(cfg.gain_elements, dtype=int)
        self.odd = np.isin(elements, cfg.odd_elements)
        self.ones = np.ones(len(elements))

    @property
    def size(self) -> int:
        """Input neurons driven by the coder (all but the bias neuron)."""
        return len(self.components)

    def drives(self, xh: np.ndarray) -> np.ndarray:
        """|x_c| scaled by drive_max / range_c, saturated at drive_max."""
        return np.minimum(np.abs(xh[self.components]) * self.scale, self.cfg.drive_max)

    def parities(self, xh: np.ndarray) -> np.ndarray:
        """p_j: sign(x_parity) (1 at 0) for the odd elements, 1 for the others."""
        if self.odd.any():
            sign = -1.0 if xh[self.cfg.parity_state] < 0 else 1.0
            return np.where(self.odd, sign, 1.0)
        return self.ones


class EvidenceCoder:
    """The drives of the evidence input neurons (``cfg.evidence_inputs``; docs/spikekal.md,
    "Evidence inputs"), computed on the CPU from the innovation nu of this step, per
    observation channel j:

    - the running innovation variance ``v_j += (nu_j^2 - v_j) 2^-k_ev_var`` (from the
      first observed step's nu^2), and its reciprocal rounded to a power of two
      (``pow2_reciprocal``: a shift, no division);
    - ``nu``: ``min(nu_j^2 / v_j / 2^k_ev_range, 1) drive_max`` (the normalised innovation,
      squared: no square root; for an even gain its sign carries nothing);
    - ``lag``: ``l = nu_j nu_j,prev / v_j``, a push-pull pair
      ``min(max(+-l, 0) / 2^k_lag_range, 1) drive_max`` (positive: the innovations are
      correlated, the gain too small or a manoeuvre; negative: the gain too large); 0 on
      the step after a missed frame.

    Inputs are ordered channel by channel, then by kind (nu, lag+, lag-). ``channel`` gives
    each input's observation channel: its synapses reach the outputs of that column of K
    only."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        m = cfg.n_obs
        per = sum(EVIDENCE_KINDS[k] for k in cfg.evidence_inputs)
        self.size = cfg.n_evidence
        self.channel = np.repeat(np.arange(m), per)
        self.var: np.ndarray | None = None
        self.prev: np.ndarray | None = None
        self.drive = np.zeros(self.size)
        self.keep = 2.0 ** -cfg.k_ev_var

    def combinations(self, tie: bool) -> np.ndarray:
        """The adaptation's regressors over the inputs (one row each): every input alone,
        or with ``tie`` a lag pair as one signed regressor (lag+ minus lag-)."""
        eye, i = np.eye(self.size), 0
        rows: list[np.ndarray] = []
        for _ in range(self.cfg.n_obs):
            for kind in self.cfg.evidence_inputs:
                if kind == "nu" or not tie:
                    width = 1 if kind == "nu" else 2
                    rows.extend(eye[i:i + width])
                else:
                    width = 2
                    rows.append(eye[i] - eye[i + 1])
                i += width
        return np.array(rows)

    def observe(self, nu: np.ndarray) -> np.ndarray:
        """This step's drives from its innovation nu (m)."""
        cfg, dmax = self.cfg, self.cfg.drive_max
        nu = np.asarray(nu, dtype=float)
        nu2 = nu * nu
        self.var = nu2.copy() if self.var is None else self.var + (nu2 - self.var) * self.keep
        inv = np.array([pow2_reciprocal(v) for v in self.var])
        out = []
        for j in range(cfg.n_obs):
            for kind in cfg.evidence_inputs:
                if kind == "nu":
                    out.append(min(nu2[j] * inv[j] * 2.0 ** -cfg.k_ev_range, 1.0) * dmax)
                else:
                    lag = 0.0 if self.prev is None else nu[j] * self.prev[j] * inv[j]
                    scale = 2.0 ** -cfg.k_lag_range
                    out.append(min(max(lag, 0.0) * scale, 1.0) * dmax)
                    out.append(min(max(-lag, 0.0) * scale, 1.0) * dmax)
        self.prev = nu.copy()
        self.drive = np.array(out)
        return self.drive

    def skip(self) -> None:
        """A missed frame: no lag product across it; the drives stay as they were."""
        self.prev = None
