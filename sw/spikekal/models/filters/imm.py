"""Interacting multiple models (IMM; Bar-Shalom, Li and Kirubarajan 2001, section 11.6):
the standard filter for a manoeuvring target, the classical rival a learned gain must
beat on the UAV.

A bank of Kalman filters, one per motion model, with Markov switching between the
models. Per step, with mode probabilities mu and the Markov matrix M (M[i, j] the
probability of switching from model i to model j):

1. Mixing: ``cbar_j = sum_i M_ij mu_i``, ``w_ij = M_ij mu_i / cbar_j``; filter j starts its
   prediction from ``x0_j = sum_i w_ij x_i``, ``P0_j = sum_i w_ij (P_i + (x_i - x0_j)(...)^T)``.
2. Each filter predicts (its own model and Q) and updates on the observation (the shared R).
3. Mode probabilities ``mu_j ~ cbar_j N(y_j; 0, S_j)`` (y_j, S_j filter j's innovation and
   its covariance), normalised; the estimate is ``x = sum_j mu_j x_j`` with the spread of
   the means in ``P``.

A missed frame (``update(None)``) is predict-only: no likelihood, so ``mu = cbar``.

``make_imm(scenario)`` builds the bank for any scenario (a user's CSV too): the scenario's
own model with the filters' Q scaled by each of ``Q_FACTORS`` (on the linear and UAV
models: quiet, nominal and manoeuvring constant-velocity models).
"""
from __future__ import annotations

import numpy as np

from spikekal.models.filters.base import missing

# The IMM of the tables: the filters' Q times these factors, staying in a model with
# probability STAY per step (docs/decisions.md, "IMM").
Q_FACTORS = (1.0, 10.0, 100.0)
STAY = 0.95


class IMM:
    """IMM estimator (filterpy convention) over models sharing H and R.

    ``models``: one per mode, each with ``f(x)`` and ``jacobian(x)`` (a linear model, or a
    nonlinear one: then each mode is an EKF); ``Qs`` their process covariances; every mode
    starts at ``x0, P0``, mode j with probability ``mu[j]``; ``M[i, j]`` is the
    probability of switching from mode i to j. The bank is held as arrays (modes x ...),
    so a step is a few batched operations, not a loop over filter objects.
    """

    neurons: int | None = None

    def __init__(self, models, Qs, R, x0, P0, mu, M):
        k = len(models)
        if k < 2 or len(Qs) != k:
            raise ValueError("an IMM needs at least two models, each with its own Q")
        self.models = list(models)
        self.H = np.asarray(models[0].H, dtype=float)
        self.Qs = np.array([np.asarray(Q, dtype=float) for Q in Qs])
        self.R = np.asarray(R, dtype=float)
        self.mu = np.asarray(mu, dtype=float) / np.sum(mu)
        self.M = np.asarray(M, dtype=float)
        if self.M.shape != (k, k) or not np.allclose(self.M.sum(axis=1), 1.0):
            raise ValueError("M must be a square matrix of switching probabilities whose rows "
                             "sum to 1, one row per model")
        n, m = len(x0), self.H.shape[0]
        self.xs = np.tile(np.asarray(x0, dtype=float), (k, 1))          # per mode, k x n
        self.Ps = np.tile(np.asarray(P0, dtype=float), (k, 1, 1))       # k x n x n
        self.Fs = np.tile(np.eye(n), (k, 1, 1))
        self.Ks = np.zeros((k, n, m))
        self.cbar = self.mu @ self.M
        self.log_likelihood = np.zeros(k)      # of each mode's last innovation
        self._I = np.eye(n)
        self._combine()

    @property
    def K(self) -> np.ndarray:
        """The mode-weighted gain ``sum_j mu_j K_j`` (what the gain figures show)."""
        return np.einsum("j,jab->ab", self.mu, self.Ks)

    @property
    def F(self) -> np.ndarray:
        """The mode-weighted transition matrix of the last prediction."""
        return np.einsum("j,jab->ab", self.mu, self.Fs)

    @property
    def Q(self) -> np.ndarray:
        """The mode-weighted process covariance."""
        return np.einsum("j,jab->ab", self.mu, self.Qs)

    def predict(self) -> None:
        """Mix the modes' estimates into each mode's start, then each mode predicts."""
        self.cbar = self.mu @ self.M
        w = self.M * self.mu[:, None] / np.maximum(self.cbar, 1e-300)[None, :]   # w[i, j]
        x0 = w.T @ self.xs                                       # mode j's start, k x n
        d = self.xs[:, None, :] - x0[None, :, :]                 # x_i - x0_j, k x k x n
        P0 = (np.einsum("ij,iab->jab", w, self.Ps)
              + np.einsum("ij,ija,ijb->jab", w, d, d))
        for j, model in enumerate(self.models):
            self.Fs[j] = model.jacobian(x0[j])
            self.xs[j] = model.f(x0[j])
        F = self.Fs
        self.Ps = F @ P0 @ F.transpose(0, 2, 1) + self.Qs
        self.mu = self.cbar.copy()
        self._combine()

    def update(self, z) -> None:
        """Update every mode (Joseph form); mode probabilities from the likelihoods of
        their innovations, normalised in the log domain (a far-off mode's likelihood
        underflows)."""
        if missing(z):
            return
        H, R = self.H, self.R
        y = np.asarray(z, dtype=float).reshape(-1)[None, :] - self.xs @ H.T      # k x m
        PHt = self.Ps @ H.T                                                       # k x n x m
        S = H @ PHt + R                                                           # k x m x m
        S_inv = np.linalg.inv(S)
        self.Ks = PHt @ S_inv
        self.xs = self.xs + np.einsum("jam,jm->ja", self.Ks, y)
        IKH = self._I - self.Ks @ H
        self.Ps = (IKH @ self.Ps @ IKH.transpose(0, 2, 1)
                   + self.Ks @ R @ self.Ks.transpose(0, 2, 1))
        _, logdet = np.linalg.slogdet(S)
        mahalanobis = np.einsum("ja,jab,jb->j", y, S_inv, y)
        self.log_likelihood = -0.5 * (mahalanobis + logdet + y.shape[1] * np.log(2 * np.pi))
        log_mu = np.log(np.maximum(self.cbar, 1e-300)) + self.log_likelihood
        mu = np.exp(log_mu - log_mu.max())
        self.mu = mu / mu.sum()
        self._combine()

    def _combine(self) -> None:
        """The estimate and covariance of the mixture at the current mode probabilities."""
        self.x = self.mu @ self.xs
        d = self.xs - self.x
        self.P = (np.einsum("j,jab->ab", self.mu, self.Ps)
                  + np.einsum("j,ja,jb->ab", self.mu, d, d))


def switching_matrix(models: int, stay: float) -> np.ndarray:
    """Markov matrix: stay with probability ``stay``, else any other model alike."""
    if models == 1:
        return np.ones((1, 1))
    M = np.full((models, models), (1.0 - stay) / (models - 1))
    np.fill_diagonal(M, stay)
    return M


def make_imm(scenario, q_factors=Q_FACTORS, stay: float = STAY) -> IMM:
    """The IMM of a scenario: its model with the filters' Q scaled by each factor, the
    filters' R, every mode started at the filters' x0, P0, equal mode probabilities."""
    Q = np.asarray(scenario.Q, dtype=float)
    k = len(q_factors)
    return IMM([scenario.model] * k, [f * Q for f in q_factors], scenario.R, scenario.x0,
               scenario.P0, np.full(k, 1.0 / k), switching_matrix(k, stay))
