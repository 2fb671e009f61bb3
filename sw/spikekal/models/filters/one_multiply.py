"""The one-multiply rival of Spike-Kal's network (the ablation ``one-multiply``): the best
affine function of the network's low-passed inputs per gain element, fitted on the
teacher. It is what the network must beat: if a trained network is an affine map of its
inputs, this row equals it.

``K_j = p_j (beta_j . L(u) + c_j)``: u the drives of the network's state input neurons
(``spikekal.models.snn.inputs``; the bias neuron is the constant term), L the low-pass
the network's decoder applies to an output's spikes (per step ``L += (u - L) 2^-k``,
``k = k_dec - log2(T)``), p_j the parity read-out the network has. beta_j and c_j are
the least-squares fit of the teacher's gain (in the parity frame) over its observed
steps from ``n_settle`` to the end of the teacher phase; an odd element has no
constant, as in the network. A coefficient is bounded as the network's weight is,
``|beta_ji| <= a_j w_max`` (a_j the read-out slope the network would have), and the
constant refitted to the bounded coefficients. After the teacher the coefficients stay
and the constants adapt as the network's decoder constants do. On a model whose
network sees only the bias neuron (linear, uav) the rival is the teacher's mean gain
over those steps, adapted.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.config import NetworkConfig
from spikekal.models.snn.decoder import readout_slope
from spikekal.models.snn.inputs import InputCoder
from spikekal.models.snn.network import connectivity, evidence_columns


def fit_affine(features: np.ndarray, targets: np.ndarray, intercept: bool,
               bound: float = np.inf) -> tuple[np.ndarray, float]:
    """Least squares ``targets ~ features @ beta + c`` (c = 0 without ``intercept``);
    features samples x inputs. Returns (beta, c); an input that never varies gets 0 (with
    an intercept its share is the constant's; without, an input that is always 0 has
    none). With a ``bound``, beta is clipped to +-bound and the constant refitted to the
    clipped beta."""
    X = np.asarray(features, dtype=float).reshape(len(targets), -1)
    y = np.asarray(targets, dtype=float)
    beta = np.zeros(X.shape[1])
    varies = (np.ptp(X, axis=0) > 1e-12 * (1.0 + np.abs(X).max(axis=0))
              if intercept else np.any(X != 0, axis=0))
    A = X[:, varies]
    if intercept:
        A = np.hstack([A, np.ones((len(y), 1))])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    beta[varies] = coef[:-1] if intercept else coef
    if np.any(np.abs(beta) > bound):
        beta = np.clip(beta, -bound, bound)
        return beta, float(np.mean(y - X @ beta)) if intercept else 0.0
    return beta, float(coef[-1]) if intercept else 0.0


class AffineGain:
    """The affine read-out of the low-passed input drives, fitted once on the teacher."""

    def __init__(self, cfg: NetworkConfig):
        self.cfg = cfg
        self.coder = InputCoder(cfg)
        self.odd = self.coder.odd
        self.ev = evidence_columns(cfg)                         # state drives, then evidence
        size = self.ev.stop
        self.reaches = connectivity(cfg)[:, :size]              # the bias is the constant
        self.shift = 2.0 ** -max(cfg.k_dec - (cfg.ticks.bit_length() - 1), 0)
        outputs = len(cfg.gain_elements)
        self.low = np.zeros(size)                               # L(u)
        self.beta = np.zeros((outputs, size))
        self.c = np.zeros(outputs)
        self.parity = np.ones(outputs)
        self.samples: list[tuple[np.ndarray, np.ndarray]] = []  # (L(u), p K*) per step

    def run(self, xh: np.ndarray, evidence: np.ndarray | None = None) -> np.ndarray:
        """One step: low-pass the drives (the state's, then the evidence drives, as the
        network's inputs get them); returns ``p_j beta_j . L(u)`` per output (the part
        that plays the network's role, applied frame)."""
        u = self.coder.drives(xh)
        if evidence is not None:
            u = np.concatenate([u, evidence])
        self.low += (u - self.low) * self.shift
        self.parity = self.coder.parities(xh)
        return self.parity * self.part()

    def part(self) -> np.ndarray:
        """``beta_j . L(u)`` per output, in the parity frame."""
        return self.beta @ self.low

    def record(self, target: np.ndarray) -> None:
        """Keep this step's L(u) and the teacher's gain ``target`` (flat, applied frame)."""
        elements = np.asarray(self.cfg.gain_elements, dtype=int)
        self.samples.append((self.low.copy(), self.parity * target[elements]))

    def fit(self) -> None:
        """Least squares per output over the recorded steps; c_j the fitted constant.
        Without a recorded step (a teacher phase no longer than ``n_settle``) beta stays
        0 and the constants are what the teacher left."""
        if not self.samples:
            return
        features = np.array([s[0] for s in self.samples])
        targets = np.array([s[1] for s in self.samples])
        # the read-out slope the network would have (Decoder.set_slope's rule on these gains)
        rms = np.sqrt(np.mean(targets ** 2, axis=0))
        size = np.where(self.odd, rms, np.asarray(self.cfg.gain_scale or rms))
        bound = readout_slope(size, self.odd) * self.cfg.w_max
        for j, reach in enumerate(self.reaches):
            beta, self.c[j] = fit_affine(features[:, reach], targets[:, j], not self.odd[j],
                                         bound[j])
            self.beta[j] = 0.0
            self.beta[j, reach] = beta
        self.samples = []
