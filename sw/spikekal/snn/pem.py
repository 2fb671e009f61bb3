"""Teacher-free adaptation of the gain: the recursive prediction-error method (Ljung).

Per gain element K_ij (moved through the decoder constant c_ij, dK_ij/dc_ij = 1) a
sensitivity ``psi_ij = d xh / d K_ij`` is carried from step to step,
``psi_ij <- J ((I - K H) psi_ij + u_i e_j)`` (J the transition matrix, or the Jacobian
of f at the posterior). It is the eligibility trace of K_ij; the innovation e is the
third factor: ``-d|e|^2/2 / dK_ij = e^T H psi_ij``. The step is Gauss-Newton,
``dK = mu R^-1 g``, with the running normaliser ``R = lambda R + (1 - lambda) Psi Psi^T``
(Levenberg-damped),
and a guard: innovation outliers are not learnt from, each parameter moves at most
``pem_step_max`` per step, and a step that makes the closed loop ``J (I - K H)``
unstable is refused.
"""
from __future__ import annotations

import numpy as np

from spikekal.config import NetworkConfig


class PredictionErrorAdapter:
    """Sensitivities, normaliser and guarded Gauss-Newton steps for the flat gain."""

    def __init__(self, cfg: NetworkConfig, H: np.ndarray):
        n, m = cfg.n_state, cfg.n_obs
        self.n, self.m, self.H = n, m, np.asarray(H, dtype=float)
        size = n * m
        self.mu = 2.0 ** -cfg.k_pem_mu
        self.lam = 1.0 - 2.0 ** -cfg.k_pem_lambda
        self.warmup = cfg.pem_warmup
        self.step_max = cfg.pem_step_max
        self.outlier = cfg.pem_outlier
        self.ridge = 2.0 ** -cfg.k_pem_ridge
        self.psi = np.zeros((size, n))            # d xh / d K_ij of the prior (row i*m + j)
        self._pending = np.zeros((size, n))       # the same for the last posterior
        self.norm = np.zeros((size, size))        # running Psi Psi^T
        self.var_e = None                         # running innovation variance per channel
        self.steps = 0
        # sensitivity row i*m + j gets e_j at state i
        self._rows = np.arange(size)
        self._cols = np.repeat(np.arange(n), m)
        self._obs = np.tile(np.arange(m), n)
        self._eye_n, self._eye_p = np.eye(n), np.eye(size)

    def predict(self, J: np.ndarray):
        """Carry the sensitivities to the new prior ``xh = f(x)``; J = df/dx at x."""
        self.psi = self._pending @ J.T

    def step(self, e: np.ndarray, K: np.ndarray, J: np.ndarray) -> np.ndarray:
        """One observed step: e the innovation, K (n x m) the gain this step uses, J the
        transition for the stability guard. Returns the guarded change of K (flat)."""
        Psi = self.psi @ self.H.T                   # d(H xh)/dK
        g = Psi @ e                                 # -grad of |e|^2 / 2
        lam = self.lam
        self.norm = lam * self.norm + (1.0 - lam) * (Psi @ Psi.T)
        e2 = e * e
        self.var_e = e2.copy() if self.var_e is None else lam * self.var_e + (1.0 - lam) * e2
        self.steps += 1
        d = np.zeros(len(g))
        outlier = np.any(e2 > self.outlier ** 2 * self.var_e)
        if self.steps > self.warmup and not outlier:
            d = self.mu * np.linalg.solve(self.norm + self._ridge(), g)
            np.clip(d, -self.step_max, self.step_max, out=d)
            if not stable(J, K + d.reshape(self.n, self.m), self.H):
                d[:] = 0.0
        # d x / dK of the posterior x = xh + K e, with the gain this step used
        rows = self.psi @ (self._eye_n - K @ self.H).T
        rows[self._rows, self._cols] += e[self._obs]
        self._pending = rows
        return d

    def skip(self):
        """A step without an observation: the posterior is the prior."""
        self._pending = self.psi

    def _ridge(self) -> np.ndarray:
        """Levenberg term ``2^-k_pem_ridge`` times the normaliser's mean diagonal: keeps it
        invertible and damps steps along directions the innovation hardly sees."""
        size = self.norm.shape[0]
        return (self.ridge * np.trace(self.norm) / size + 1e-300) * self._eye_p


def stable(J: np.ndarray, K: np.ndarray, H: np.ndarray) -> bool:
    """Spectral radius of the closed-loop error map ``J (I - K H)`` below 1."""
    closed = J - J @ K @ H
    return bool(np.max(np.abs(np.linalg.eigvals(closed))) < 1.0)
