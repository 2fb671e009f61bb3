"""Innovation-based adaptive KF/EKF: the classic non-neural answer to unknown noise.

R is re-estimated by covariance matching (diag of E[e e^T] - H P H^T, e the innovation,
with exponential forgetting); Q keeps its shape and adapts a scalar scale from the
whiteness of the innovations: lag-1 correlation > 0 means the gain is too small (Q too
small relative to R), < 0 too large. Matching fixes the scale, whiteness the ratio, so
the two are identifiable, unlike estimating Q and R from E[e e^T] alone.

Where R is already the maximum-likelihood fit of the same observations (a recorded track,
``Scenario.r_fitted``), R is held and only the Q scale adapts: a manoeuvre's innovations
are process noise, and covariance matching books them as measurement noise, so the gain
would fall in every turn (on the real-track test set that took the adaptive KF 45-254 %
above the raw measurements; docs/real-tracks.md).
"""
from __future__ import annotations

import numpy as np

from spikekal.models.filters.base import missing
from spikekal.models.filters.kalman import KalmanFilter


class AdaptiveKalmanFilter(KalmanFilter):
    """KF/EKF whose R (diagonal; held with ``adapt_r`` false) and Q scale follow the
    innovations."""

    def __init__(self, model, Q, R, x0, P0, window: float = 100.0, q_rate: float = 0.02,
                 r_floor: float = 1e-2, q_limits: tuple[float, float] = (1e-4, 1e4),
                 adapt_r: bool = True):
        super().__init__(model, Q, R, x0, P0)
        self.adapt_r = adapt_r
        self.Q_shape = self.Q.copy()
        self.q_scale = 1.0
        self.forget = 1.0 / window               # weight of the newest innovation
        self.q_rate = q_rate                     # log-scale step per unit of lag-1 correlation
        self.r_min = r_floor * np.diag(self.R)   # R never falls below this fraction of the start
        self.q_limits = q_limits
        self.c0 = np.diag(self.H @ self.P @ self.H.T + self.R).copy()   # E[e^2] per component
        self.c1 = np.zeros_like(self.c0)                                # E[e_t e_{t-1}]
        self.prev_e = None

    def predict(self) -> None:
        self.Q = self.q_scale * self.Q_shape
        super().predict()

    def update(self, z) -> None:
        """Adapt R (with ``adapt_r``) and the Q scale from this innovation, then the
        usual update."""
        if missing(z):
            self.prev_e = None
            return
        e = np.asarray(z, dtype=float) - self.H @ self.x
        a = self.forget
        self.c0 = (1 - a) * self.c0 + a * e * e
        if self.prev_e is not None:
            self.c1 = (1 - a) * self.c1 + a * e * self.prev_e
            rho = float(np.mean(self.c1 / self.c0))
            self.q_scale = float(np.clip(self.q_scale * np.exp(self.q_rate * rho), *self.q_limits))
        self.prev_e = e
        if self.adapt_r:
            hph = np.diag(self.H @ self.P @ self.H.T)
            self.R = np.diag(np.maximum(self.c0 - hph, self.r_min))
        super().update(z)


def make_adaptive(scenario) -> AdaptiveKalmanFilter:
    """The adaptive KF/EKF of a scenario, started from the filters' mismatched Q and R (R
    held where it was fitted to the same observations)."""
    return AdaptiveKalmanFilter(scenario.model, scenario.Q, scenario.R, scenario.x0, scenario.P0,
                                adapt_r=not scenario.r_fitted)
