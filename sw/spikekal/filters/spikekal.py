"""Spike-Kal: a Kalman-form filter whose gain comes from a two-layer spiking network.

Per step (algorithm.md, Spike-Kal 1-7): prior ``xh = f(x)``; features ``dx`` (previous
posterior minus previous prior) and ``dy`` (innovation); the network's decoded gain K;
posterior ``x = xh + K dy``. For the first ``n_train`` steps a mismatched KF/EKF runs
alongside as teacher: its gain updates the state and trains the network (R-STDP with a
per-neuron reward from the gain error, LMS on the decoder). After it, the network gives
K alone and keeps adapting without a teacher by the recursive prediction-error method.
"""
from __future__ import annotations

import numpy as np

from spikekal.config import NetworkConfig
from spikekal.errors import UserError
from spikekal.snn.network import GainNetwork
from spikekal.snn.pem import PredictionErrorAdapter, stable
from spikekal.snn.plasticity import saturating_reward

VARIANTS = ("full", "teacher-only", "decoder-only", "frozen-teacher")


class SpikeKal:
    """The filter (filterpy convention: ``x, P, Q, R, F, H, K``, ``predict()``, ``update(z)``).

    ``model`` supplies ``f(x)``, ``jacobian(x)`` and ``H``; ``teacher`` is a KF/EKF object
    with the same convention, started at the same x. Variants (ablations):
    ``full`` network + adaptation; ``teacher-only`` network trained by the teacher, no
    adaptation (the paper's method); ``decoder-only`` K from the decoder constants alone
    (no spiking network), adapted like ``full``; ``frozen-teacher`` K frozen at the
    teacher's final gain.
    """

    def __init__(self, model, teacher, cfg: NetworkConfig, variant: str = "full"):
        if variant not in VARIANTS:
            raise UserError(f"unknown Spike-Kal variant {variant!r}; choose one of {', '.join(VARIANTS)}")
        self.model, self.teacher, self.cfg, self.variant = model, teacher, cfg, variant
        n, m = cfg.n_state, cfg.n_obs
        self.H = np.asarray(model.H, dtype=float)
        self.x = np.array(teacher.x, dtype=float).reshape(n)
        self.F = np.eye(n)
        self.K = np.zeros((n, m))
        self.xh = self.x.copy()
        self.dx = np.zeros(n)
        self.t = 0
        self.net = GainNetwork(cfg) if variant in ("full", "teacher-only") else None
        self.c = np.zeros(n * m)          # decoder constants of the decoder-only variant
        self.adapter = (PredictionErrorAdapter(cfg, self.H)
                        if cfg.adapt and variant in ("full", "decoder-only") else None)
        self.neurons = cfg.neurons
        self._feature_power = np.zeros(n + m)   # sum of squared features before n_settle
        self._feature_count = 0
        self.gain_error = []              # |K - K*| (max over elements) per teacher step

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
            self.adapter.predict(self.F)
        if self.training:
            self.teacher.predict()

    def update(self, z):
        """Posterior from the observation z (None or NaN: predict-only step)."""
        n, m = self.cfg.n_state, self.cfg.n_obs
        if z is None or np.any(np.isnan(np.asarray(z, dtype=float))):
            self._skip()
            return
        dy = np.asarray(z, dtype=float).reshape(m) - self.H @ self.xh
        features = np.concatenate([self.dx, dy])
        if self.net is not None and self.t < self.cfg.n_settle:
            self._feature_power += features * features
            self._feature_count += 1
        k = self._network_gain(features)
        if self.training:
            self.teacher.update(z)
            target = np.asarray(self.teacher.K, dtype=float).reshape(n * m)
            self._teach(k, target)
            self.K = target.reshape(n, m)
            x = np.array(self.teacher.x, dtype=float).reshape(n)
        else:
            if self.variant == "frozen-teacher":
                k = self._frozen
            elif self.net is not None and not stable(self.F, k.reshape(n, m), self.H):
                k = self.K.reshape(n * m)       # guard: keep the last gain, which was stable
            self.K = k.reshape(n, m)
            x = self.xh + self.K @ dy
        if self.adapter is not None:
            step = self.adapter.step(dy, self.K, self.F)
            if not self.training:
                self._adapt(step)
        self.dx = x - self.xh
        self.x = x
        self._next_step()

    def _next_step(self):
        """Count the step; calibrate the inputs after the transient, freeze the teacher's
        gain (for ``frozen-teacher``) when the teacher stops."""
        self.t += 1
        if self.t == self.cfg.n_settle and self.net is not None:
            self._calibrate_inputs()
        if self.t == self.cfg.n_train:
            self._frozen = np.asarray(self.teacher.K, dtype=float).reshape(-1).copy()

    def _calibrate_inputs(self):
        """Input shifts from the features seen during the transient: one RMS drives half
        the threshold per tick (the model-based shifts of ``input_shifts`` are only a
        start: linearised at x0 they can be far off, e.g. on Lorenz)."""
        rms = np.sqrt(self._feature_power / max(self._feature_count, 1))
        self.net.set_input_shift(shifts_for(rms))

    def _network_gain(self, features: np.ndarray) -> np.ndarray:
        """Flat gain from the network (or the decoder constants alone)."""
        if self.net is None:
            return self.c.copy()
        return self.net.run(features, learn=self.training)

    def _teach(self, k: np.ndarray, target: np.ndarray):
        """Teacher phase: reward from the gain error, R-STDP, LMS on the decoder."""
        error = target - k
        self.gain_error.append(float(np.max(np.abs(error))))
        cfg = self.cfg
        if self.net is None:
            self.c += (2.0 ** -cfg.k_lr_c) * error
            return
        dec = self.net.decoder
        if self.t < cfg.n_settle:       # the teacher's start-up transient: constants only
            dec.c += (2.0 ** -cfg.k_lr_c) * error
            return
        sign = np.where(dec.a < 0, -1.0, 1.0)   # more spikes raise K_j when a_j >= 0
        self.net.reinforce(saturating_reward(error, cfg.k_reward) * sign, cfg.k_lr_w)
        dec.lms(error, cfg.k_lr_c, cfg.k_lr_a)

    def _adapt(self, step: np.ndarray):
        """Teacher-free phase: the prediction-error step moves the decoder constants."""
        if self.net is None:
            self.c += step
        else:
            self.net.decoder.c += step

    def _skip(self):
        """Missed observation: the posterior is the prior; sensitivities just propagate."""
        n = self.cfg.n_state
        if self.training:
            self.teacher.update(None)
        if self.adapter is not None:
            self.adapter.skip()
        self.x = self.xh.copy()
        self.dx = np.zeros(n)
        self._next_step()


def config_for(scenario, **overrides) -> NetworkConfig:
    """The network configuration of a scenario: its dimensions, input shifts from the
    filter-side (mismatched) noise model, and the tuned constants (docs/spikekal.md)."""
    n, m = scenario.n, scenario.m
    fields = dict(SCENARIO_CONSTANTS.get(scenario.name.removesuffix("-step"), {}))
    fields.update(overrides)
    if "input_shift" not in fields:
        fields["input_shift"] = input_shifts(scenario)
    return NetworkConfig(n_state=n, n_obs=m, **fields)


def input_shifts(scenario) -> tuple[int, ...]:
    """Power-of-two input scaling so a one-sigma feature drives about half the
    threshold per tick (with k_mem = 3 the neuron fires above about 0.25 sigma and once
    per tick from about 2 sigma, the rate rising in between):
    dy_j by the predicted innovation std, dx_i by the std of the teacher's steady
    correction K dy (both from the filter's own Q, R: no truth is used)."""
    K, S = steady_gain(scenario)
    dy_std = np.sqrt(np.diag(S))
    dx_std = np.sqrt(np.diag(K @ S @ K.T))
    return shifts_for(np.concatenate([dx_std, dy_std]))


def shifts_for(std) -> tuple[int, ...]:
    """The power-of-two scaling that makes ``std`` drive half the threshold per tick."""
    return tuple(int(np.clip(np.round(-np.log2(max(float(s), 1e-12))) - 1, -16, 16)) for s in std)


def steady_gain(scenario, iterations: int = 500):
    """Gain and innovation covariance of the mismatched KF after ``iterations`` Riccati
    steps, linearised at the filters' initial estimate."""
    F = scenario.model.jacobian(np.asarray(scenario.x0, dtype=float))
    H, Q, R = scenario.H, scenario.Q, scenario.R
    P = np.array(scenario.P0, dtype=float)
    for _ in range(iterations):
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        IKH = np.eye(len(P)) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T     # Joseph form: stays PSD for an unstable F
    return K, S


# Tuned per scenario on seeds 0-3 (docs/spikekal.md says why each differs).
SCENARIO_CONSTANTS: dict[str, dict] = {
    "linear": {"k_pem_mu": 10, "k_pem_ridge": 6},
    "lorenz": {"k_pem_mu": 6, "k_pem_ridge": 2},
    "uav": {"k_pem_mu": 8},
}


def make_spikekal(scenario, variant: str = "full", **overrides) -> SpikeKal:
    """Spike-Kal for a scenario, its mismatched KF/EKF as teacher."""
    from spikekal.filters.kalman import make_kf

    return SpikeKal(scenario.model, make_kf(scenario), config_for(scenario, **overrides), variant)
