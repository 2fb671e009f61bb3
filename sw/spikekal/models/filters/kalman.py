"""Kalman filters: KF (linear model) / EKF (linearised at the posterior), and the oracle.

One class serves both KF and EKF: the prior is ``model.f(x)`` and the covariance is
propagated with ``F = model.jacobian(x)``, which is the exact KF for a linear model.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.filters.base import missing


class KalmanFilter:
    """KF/EKF with fixed Q and R (the paper's baselines use mismatched ones)."""

    neurons: int | None = None

    def __init__(self, model, Q, R, x0, P0):
        self.model = model
        self.Q = np.array(Q, dtype=float)
        self.R = np.array(R, dtype=float)
        self.x = np.array(x0, dtype=float)
        self.P = np.array(P0, dtype=float)
        self.H = np.asarray(model.H, dtype=float)
        self.F = np.eye(self.x.size)
        self.K = np.zeros((self.x.size, self.H.shape[0]))
        self.y = np.zeros(self.H.shape[0])          # last innovation
        self.S = np.eye(self.H.shape[0])            # last innovation covariance
        self._I = np.eye(self.x.size)

    def predict(self) -> None:
        """x <- f(x), P <- F P F^T + Q with F the Jacobian at the posterior."""
        self.F = self.model.jacobian(self.x)
        self.x = self.model.f(self.x)
        self.P = self.F @ self.P @ self.F.T + self.Q

    def update(self, z) -> None:
        """Standard measurement update (Joseph form); a missed frame leaves the prior."""
        if missing(z):
            return
        H = self.H
        self.y = np.asarray(z, dtype=float) - H @ self.x
        PHt = self.P @ H.T
        self.S = H @ PHt + self.R
        self.K = PHt / self.S[0, 0] if self.S.shape == (1, 1) else PHt @ np.linalg.inv(self.S)
        self.x = self.x + self.K @ self.y
        IKH = self._I - self.K @ H
        self.P = IKH @ self.P @ IKH.T + self.K @ self.R @ self.K.T


class OracleKalmanFilter(KalmanFilter):
    """KF/EKF told the true Q and R of every step (the limit a learned gain can approach)."""

    def __init__(self, model, Q_true, R_true, x0, P0):
        super().__init__(model, Q_true[0], R_true[0], x0, P0)
        self.Q_true, self.R_true = Q_true, R_true
        self.step = -1

    def predict(self) -> None:
        self.step = min(self.step + 1, len(self.Q_true) - 1)
        self.Q = self.Q_true[self.step]
        self.R = self.R_true[self.step]
        super().predict()


def make_kf(scenario) -> KalmanFilter:
    """The mismatched KF/EKF of a scenario."""
    return KalmanFilter(scenario.model, scenario.Q, scenario.R, scenario.x0, scenario.P0)


def make_oracle(scenario) -> OracleKalmanFilter:
    """The KF/EKF with the scenario's true per-step Q and R."""
    return OracleKalmanFilter(scenario.model, scenario.Q_true, scenario.R_true,
                              scenario.x0, scenario.P0)
