"""Spike-Kal: a Kalman-form filter whose gain comes from a two-layer spiking network.

Per step (docs/spikekal.md): prior ``xh = f(x)``; the network, driven by the coded
prior, gives the gain K; posterior ``x = xh + K dy``. For the first ``n_train`` steps
(or observed steps: ``teacher_phase``) the scenario's mismatched KF/EKF runs alongside
as teacher: its gain updates the state and trains the network (R-STDP with a per-output
reward from the gain error, LMS on the decoder constants). After it the network gives K
alone, and the decoder constants of the elements the innovation identifies keep adapting
without a teacher by the recursive prediction-error method.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.config import EVIDENCE_KINDS, NetworkConfig, config_for
from spikekal.errors import UserError
from spikekal.models.filters.base import missing
from spikekal.models.filters.one_multiply import AffineGain
from spikekal.models.snn.gaps import GapTable, gap_class
from spikekal.models.snn.inputs import EvidenceCoder
from spikekal.models.snn.network import GainNetwork
from spikekal.models.snn.pem import PredictionErrorAdapter

ABLATIONS = ("full", "teacher-only", "decoder-only", "one-multiply", "frozen-teacher")


class SpikeKal:
    """The filter (filterpy convention: ``x, P, Q, R, F, H, K``, ``predict()``, ``update(z)``).

    ``model`` supplies ``f(x)``, ``jacobian(x)``, ``sensitivity_jacobian(x)`` and ``H``;
    ``teacher`` is a KF/EKF object with the same convention, started at the same x.
    Ablations: ``full`` network + adaptation; ``teacher-only`` network trained
    by the teacher, no adaptation (the paper's method); ``decoder-only`` K from decoder
    constants alone (no spiking network), adapted like ``full``; ``one-multiply`` the
    network replaced by the best affine function of its low-passed inputs, fitted on the
    teacher (``spikekal.models.filters.one_multiply``), its constants adapted like
    ``full``; ``frozen-teacher`` K frozen at the teacher's final gain.
    """

    def __init__(self, model, teacher, cfg: NetworkConfig, ablation: str = "full"):
        if ablation not in ABLATIONS:
            raise UserError(f"unknown Spike-Kal ablation {ablation!r}; choose one of "
                            f"{', '.join(ABLATIONS)}")
        self.model, self.teacher, self.cfg, self.ablation = model, teacher, cfg, ablation
        n, m = cfg.n_state, cfg.n_obs
        self.H = np.asarray(model.H, dtype=float)
        self.x = np.array(teacher.x, dtype=float).reshape(n)
        self.xh = self.x.copy()
        self.F = np.eye(n)
        self.K = np.zeros((n, m))
        self.t = 0
        self.net = GainNetwork(cfg) if ablation in ("full", "teacher-only") else None
        self.affine = AffineGain(cfg) if ablation == "one-multiply" else None
        self.elements = np.array(cfg.gain_elements, dtype=int)
        # the constants of the ablations without a network (the one-multiply's are its fit's)
        self.c = self.affine.c if self.affine is not None else np.zeros(len(self.elements))
        # the evidence inputs (cfg.evidence_inputs): the network's, or the one-multiply's
        self.evidence = (EvidenceCoder(cfg) if cfg.n_evidence and ablation in
                         ("full", "teacher-only", "one-multiply") else None)
        channel = ((self.evidence.channel, self.evidence.combinations(cfg.pem_tie_lag))
                   if self.evidence is not None and cfg.pem_evidence else None)
        self._ev_mean: np.ndarray | None = None
        self.adapter = (PredictionErrorAdapter(cfg, self.H, channel) if cfg.adapt and ablation in
                        ("full", "decoder-only", "one-multiply") else None)
        adapted = np.array(cfg.adapted_elements, dtype=int)
        self._adapted = np.searchsorted(self.elements, adapted)   # their output index
        self.neurons = cfg.neurons if self.net is not None else None   # '-' without a network
        self.box: tuple[np.ndarray, np.ndarray] | None = None  # (lo, hi) per output, parity frame
        self.network_share = np.zeros(n * m)       # the network's part of the last K (flat)
        self.gain_error: list[float] = []          # max |K - K*| per teacher step
        self._settle_power = np.zeros(len(self.elements))   # sum of K*^2 while settling
        self._slopes_set = False
        self.gap = 0                            # missed frames since the last observation
        self.gaps = GapTable(cfg, len(self.elements)) if cfg.gap_classes > 1 else None

    @property
    def training(self) -> bool:
        return self.t < self.cfg.n_train

    # Spike-Kal keeps no covariance: P, Q, R are the teacher's (its P stops at N_train).
    @property
    def P(self):
        return self.teacher.P

    @property
    def Q(self):
        return self.teacher.Q

    @property
    def R(self):
        return self.teacher.R

    def predict(self):
        """Prior ``xh = f(x)``; the teacher predicts too while it is active."""
        self.F = self.model.jacobian(self.x)
        self.xh = self.model.f(self.x)
        if self.adapter is not None:
            self.adapter.predict(self.model.sensitivity_jacobian(self.x))
        if self.training:
            self.teacher.predict()

    def update(self, z):
        """Posterior from the observation z (None or NaN: predict-only step)."""
        if missing(z):
            self._skip()
            return
        n, m = self.cfg.n_state, self.cfg.n_obs
        dy = np.asarray(z, dtype=float).reshape(m) - self.H @ self.xh
        evidence = self.evidence.observe(dy) if self.evidence is not None else None
        k_class = gap_class(self.gap, self.cfg.gap_classes)
        if self.gaps is not None:       # this class's constants (and box) in use
            self._constants()[:] = self.gaps.constants[k_class]
            if self.gaps.boxes:
                self.box = self.gaps.boxes[k_class]
        k, parity = self._network_gain(evidence)
        if self.training:
            self.teacher.update(z)
            target = np.asarray(self.teacher.K, dtype=float).reshape(-1)
            self._teach(k, target, parity, k_class)
            if self.gaps is not None:
                self.gaps.record(k_class, parity * target[self.elements])
            self.K = target.reshape(n, m)
            x = np.array(self.teacher.x, dtype=float).reshape(n)
        else:
            if self.ablation == "frozen-teacher":
                k = self._frozen
            elif self.box is not None:
                lo, hi = self.box
                k = k.copy()
                k[self.elements] = parity * np.clip(parity * k[self.elements], lo, hi)
            self.K = k.reshape(n, m)
            x = self.xh + self.K @ dy
        if self.adapter is not None:
            since = None if self.training else self.t - self.cfg.n_train
            step = self.adapter.step(dy, self.K, parity[self._adapted], since,
                                     self._regressors(), self._gain_sign())
            if step is not None and not self.training:
                self._adapt(step, k_class)
        if self.gaps is not None:
            self.gaps.constants[k_class] = self._constants()
        self.x = x
        self.gap = 0
        self._next_step()

    def _gain_sign(self) -> np.ndarray | None:
        """Each adapted element's gain sign in the parity frame, from its box's top, for
        the adaptation's slower fall; None without a box or without the fall."""
        if self.box is None or not self.cfg.k_pem_fall:
            return None
        return np.where(self.box[1][self._adapted] > 0, 1.0, -1.0)

    def _constants(self) -> np.ndarray:
        """The decoder constants in use (the network's, or the ablations' without one)."""
        return self.c if self.net is None else self.net.decoder.c

    def _regressors(self) -> np.ndarray | None:
        """The evidence coefficients' regressors of this step: the low-passed evidence
        drives (the network's input decoder traces; the one-multiply's L(u))."""
        if self.evidence is None:
            return None
        if self.net is not None:
            phi = self.net.evidence_rates()
        else:
            assert self.affine is not None, "evidence without a network is the one-multiply's"
            phi = self.affine.low[self.affine.ev]
        # centred on a running mean, so a coefficient is not collinear with the constant
        if self._ev_mean is None:
            self._ev_mean = phi.copy()
        else:
            self._ev_mean += (phi - self._ev_mean) * 2.0 ** -self.cfg.k_ev_var
        return phi - self._ev_mean

    def _network_gain(self, evidence=None) -> tuple[np.ndarray, np.ndarray]:
        """Flat gain and the parity of each output (decoder constants alone without a network,
        the affine read-out and its constants for the one-multiply)."""
        if self.affine is not None:
            part = self.affine.run(self.xh, evidence)
            self.network_share = np.zeros(self.cfg.n_state * self.cfg.n_obs)
            self.network_share[self.elements] = part
            out = self.network_share.copy()
            out[self.elements] += self.affine.parity * self.c
            return out, self.affine.parity
        if self.net is None:
            out = np.zeros(self.cfg.n_state * self.cfg.n_obs)
            out[self.elements] = self.c
            return out, np.ones(len(self.elements))
        k = self.net.run(self.xh, learn=self.training, evidence=evidence)
        self.network_share = self.net.network_part()
        return k, self.net.parity

    def _teach(self, k: np.ndarray, target: np.ndarray, parity: np.ndarray, k_class: int = 0):
        """Teacher phase: LMS on the decoder constants, R-STDP from the gain error. At a
        step after a gap (class k_class > 0) only the class's constants learn
        (``GapTable.teach``); the network and class 0 learn from the steps of class 0."""
        cfg = self.cfg
        self.gain_error.append(float(np.max(np.abs(target - k))))
        error = parity * (target - k)[self.elements]         # in the parity frame
        if k_class:
            assert self.gaps is not None, "a class above 0 needs gap_classes > 1"
            learns = ~self.net.decoder.odd if self.net is not None else np.ones(len(error), bool)
            self.gaps.teach(self._constants(), error, learns, k_class)
            return
        if self.net is None:
            self.c += 2.0 ** -cfg.k_lr_settle * error
            if self.affine is not None and self.t >= cfg.n_settle:
                self.affine.record(target)
            return
        dec = self.net.decoder
        if self.t < cfg.n_settle:       # the teacher's start-up transient: constants only
            dec.c += 2.0 ** -cfg.k_lr_settle * error * ~dec.odd
            self._settle_power += target[self.elements] ** 2
            return
        if not self._slopes_set:        # read-out slopes (docs/spikekal.md, "Decoder"), at
            self._slopes_set = True     # the first observed step from n_settle on
            rms = np.sqrt(self._settle_power / max(cfg.n_settle, 1))
            size = np.where(dec.odd, rms, np.asarray(cfg.gain_scale or rms))
            before = dec.c.copy()
            dec.set_slope(size, self.net.pop.dec[self.net.post])
            if self.gaps is not None:   # every class's constants absorb the same change
                self.gaps.constants[1:] += dec.c - before
        dec.c += 2.0 ** -cfg.k_lr_c * error * ~dec.odd
        self.net.reinforce(error * 2.0 ** cfg.k_reward)

    def _adapt(self, step: np.ndarray, k_class: int = 0):
        """Teacher-free phase: the prediction-error step moves the decoder constants,
        kept so that the applied gain stays inside the box (no wind-up at its edge); with
        gap classes every class's constants move alike."""
        c = self._constants()
        a = self.adapter
        assert a is not None, "only the adaptation steps"
        moved = np.zeros(len(c))
        moved[self._adapted] = step[:a.constants]
        c += moved
        if len(step) > a.constants:      # the evidence coefficients
            assert self._ev_mean is not None, "the regressors came before the step"
            out = self._adapted[a.owner[a.constants:]]
            # per output, the change of each evidence input's coefficient
            db = np.zeros((len(c), self.cfg.n_evidence))
            np.add.at(db, out, step[a.constants:].reshape(-1, 1) * a.combos)
            # K_j = c_j + b_j . (phi - mean): the constant takes the change of the mean part
            c -= db @ self._ev_mean
            if self.net is not None:     # K_j's network part is about a_j sum_i w_ji rate_i
                w, cfg = self.net.weights, self.cfg
                slope = self.net.decoder.a
                w[:, self.net.ev] += db / np.where(slope > 0, slope, np.inf)[:, None]
                np.clip(w, cfg.w_min, cfg.w_max, out=w)
            else:
                assert self.affine is not None, "evidence without a network is the one-multiply's"
                self.affine.beta[:, self.affine.ev] += db
        if self.box is not None:
            lo, hi = self.box
            share = (self.net.decoder.network_part(self.net.pop.dec[self.net.post])
                     if self.net is not None else self.affine.part()
                     if self.affine is not None else np.zeros(len(self.elements)))
            np.clip(c, lo - share, hi - share, out=c)
            if self.gaps is not None:
                self.gaps.spread(k_class, moved, share)

    def _next_step(self):
        """Count the step (``t``: every step, or the observed ones only when the teacher
        phase counts observations); at the end of the teacher phase fit the one-multiply's
        read-out (here, so a missed last teacher step does not skip it), freeze the
        teacher's gain (for ``frozen-teacher``) and set the box the applied gain stays in."""
        self.t += 1
        if self.t == self.cfg.n_train:
            if self.affine is not None:
                self.affine.fit()
            last = np.asarray(self.teacher.K, dtype=float).reshape(-1)
            self._frozen = last.copy()
            parity = (self.net.parity if self.net is not None else self.affine.parity
                      if self.affine is not None else np.ones(len(self.elements)))
            k = parity * last[self.elements]
            self.box = self._box_around(k)
            if self.gaps is not None:
                self.gaps.finish(self._box_around)
            if self.cfg.lag_prior > 0 and self.evidence is not None:
                odd = np.isin(self.elements, self.cfg.odd_elements)
                self._set_lag_prior(np.abs(k) * ~odd)

    def _box_around(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box [K/8, 8 K] around a gain (parity frame; an odd element's starts at 0, a
        measured element's top is at most 1: ``structure.measured_elements``)."""
        b = 2.0 ** self.cfg.k_box
        odd = np.isin(self.elements, self.cfg.odd_elements)
        measured = np.isin(self.elements, self.cfg.measured_elements)
        lo = np.where(odd, 0.0, np.minimum(k / b, k * b))
        hi = np.maximum(k / b, k * b)
        return lo, np.where(measured, np.minimum(hi, 1.0), hi)

    def _set_lag_prior(self, size: np.ndarray):
        """The lag pair's coefficients of each even element set to +-lag_prior |K*_j|
        (``lag_prior``): a gain that rises while successive innovations agree and falls
        while they alternate; on the network, the weights b / a_j of the lag+ and lag-
        synapses (a_j the read-out slope, a power of two)."""
        cfg = self.cfg
        kinds = list(cfg.evidence_inputs)
        if "lag" not in kinds:
            return
        per = sum(EVIDENCE_KINDS[k] for k in kinds)              # inputs per channel
        first = sum(EVIDENCE_KINDS[k] for k in kinds[:kinds.index("lag")])   # lag+'s column
        m = cfg.n_obs
        b = cfg.lag_prior * size
        for j, e in enumerate(self.elements):
            col = (e % m) * per + first
            if self.net is not None:
                a = self.net.decoder.a[j]
                w = b[j] / a if a > 0 else 0.0
                self.net.weights[j, self.net.ev.start + col] = np.clip(w, cfg.w_min, cfg.w_max)
                self.net.weights[j, self.net.ev.start + col + 1] = np.clip(-w, cfg.w_min,
                                                                           cfg.w_max)
            elif self.affine is not None:
                self.affine.beta[j, self.affine.ev.start + col] = b[j]
                self.affine.beta[j, self.affine.ev.start + col + 1] = -b[j]

    def _skip(self):
        """Missed observation: the posterior is the prior; sensitivities just propagate.
        It counts as a step of the teacher phase unless that counts observations."""
        if self.training:
            self.teacher.update(None)
        if self.adapter is not None:
            self.adapter.skip()
        if self.evidence is not None:
            self.evidence.skip()
        self.x = self.xh.copy()
        self.gap += 1
        if self.cfg.teacher_phase == "steps":
            self._next_step()


def make_spikekal(scenario, ablation: str = "full", **overrides) -> SpikeKal:
    """Spike-Kal for a scenario, its mismatched KF/EKF as teacher."""
    from spikekal.models.filters.kalman import make_kf

    return SpikeKal(scenario.model, make_kf(scenario), config_for(scenario, **overrides), ablation)
