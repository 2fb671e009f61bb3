"""Teacher-free adaptation of the gain: the recursive prediction-error method (Ljung),
restricted to the gain elements the innovation identifies and made cheap enough for
firmware.

Per adapted element K_ij a sensitivity ``psi_ij = d xh / d K_ij`` is carried from step
to step, ``psi_ij <- J_s ((I - K H) psi_ij + u_i e_j)`` (J_s the model's sensitivity
transition). It is the eligibility trace of K_ij; the innovation e is the third
factor: ``g_ij = -d|e|^2/2 / dK_ij = e^T H psi_ij``. The step is Gauss-Newton within
each observation channel's block of elements (the adapted elements of one column of
K; a channel's gains are strongly collinear, different channels hardly couple),
``dK_B = mu N_B^-1 g_B`` with the running normaliser
``N = lambda N + (1 - lambda) Psi Psi^T`` plus a Levenberg ridge. A block of one or two
is solved by its adjugate over the determinant rounded to a power of two (no
division); a larger one by its LDL^T factorisation, one reciprocal per pivot, each
pivot at least the ridge (``block_solve``). Guards:
innovation outliers are not learnt from, and each element moves at most
``pem_step_max`` per step (the filter also keeps K inside a box around the teacher's
gain).

Decimation (``pem_every`` = D, a power of two): the sensitivities, the gradient and the
outlier test run every step, the gradient is summed over D steps, and every D-th step
each channel updates its normaliser block (from that step's Psi) and innovation
variance (from the mean e^2 of the D steps) with the forgetting of D steps,
``1 - D 2^-k``, and takes its block step with the summed gradient and ``mu`` unchanged
(so the adaptation moves as far per D steps as D single steps would), clamped at
``D pem_step_max``. ``pem_stagger`` gives channel j the phase j mod D, so a step does at
most one block's solve when D >= m.
"""
from __future__ import annotations

import numpy as np

from spikekal.models.config import NetworkConfig

ADJUGATE_BLOCK = 2   # blocks up to this size are solved by the adjugate, larger by LDL^T


def pow2_exponent(x: float) -> int:
    """The power of two nearest x > 0 in the integer sense: b with x in [2^b, 1.5 2^b)
    gives b, x in [1.5 2^b, 2^(b+1)) gives b + 1 (the leading one and the bit after it)."""
    m, e = np.frexp(x)                 # x = m 2^e, m in [0.5, 1)
    return int(e) if m >= 0.75 else int(e) - 1


def pow2_reciprocal(x: float) -> float:
    """2^-b with b = pow2_exponent(x) for x > 0 (a shift, no division), else 0."""
    return float(2.0 ** -pow2_exponent(x)) if x > 0 else 0.0


def block_solve(N: np.ndarray, g: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """N^-1 g for a symmetric positive (semi-)definite N: ``adj(N) g / det(N)`` with 1/det
    rounded to a power of two for b <= ADJUGATE_BLOCK; for a larger block the LDL^T
    solve (``ldl_solve``) with every pivot at least ``floor`` (0 when floor <= 0: no data)."""
    b = len(g)
    if b == 1:
        return g * pow2_reciprocal(N[0, 0])
    if b == 2:
        a, c, d = N[0, 0], N[0, 1], N[1, 1]
        adj_g = np.array([d * g[0] - c * g[1], a * g[1] - c * g[0]])
        return adj_g * pow2_reciprocal(a * d - c * c)
    return ldl_solve(N, g, floor) if floor > 0 else np.zeros(b)


def ldl_solve(N: np.ndarray, g: np.ndarray, floor: float) -> np.ndarray:
    """N^-1 g by N = L D L^T (L unit lower triangular), each pivot D_j at least ``floor``:
    U = L D column by column, L = U / D, then L y = g, z = y / D, L^T x = z. The fixed
    point computes the same steps, 1/D_j by one reciprocal."""
    b = len(g)
    L, U, D = np.eye(b), np.zeros((b, b)), np.zeros(b)
    for j in range(b):
        D[j] = max(N[j, j] - sum(U[j, k] * L[j, k] for k in range(j)), floor)
        for i in range(j + 1, b):
            U[i, j] = N[i, j] - sum(U[i, k] * L[j, k] for k in range(j))
            L[i, j] = U[i, j] / D[j]
    y = np.array(g, dtype=float)
    for i in range(b):
        y[i] -= sum(L[i, k] * y[k] for k in range(i))
    x = y / D
    for i in reversed(range(b)):
        x[i] -= sum(L[k, i] * x[k] for k in range(i + 1, b))
    return x


class PredictionErrorAdapter:
    """Sensitivities, block normalisers and guarded Gauss-Newton steps for the adapted elements."""

    def __init__(self, cfg: NetworkConfig, H: np.ndarray, evidence_channel=None):
        n, m = cfg.n_state, cfg.n_obs
        self.n, self.m, self.H = n, m, np.asarray(H, dtype=float)
        self.elements = np.array(cfg.adapted_elements, dtype=int)
        # parameters: the adapted elements' constants, then, with ``evidence_channel`` (the
        # channel of each evidence input, and the combinations: rows over the evidence
        # inputs, each one regressor phi . row, a push-pull pair sharing one signed
        # coefficient as +1, -1), one coefficient per adapted element and combination of
        # its channel, K_el += b phi . row (docs/spikekal.md, "Evidence inputs")
        owner, combos = list(range(len(self.elements))), []
        if evidence_channel is not None:
            channel, rows = evidence_channel
            for a, el in enumerate(self.elements):
                for row in rows:
                    if np.all(channel[row != 0] == el % m):
                        owner.append(a)
                        combos.append(row)
        self.owner = np.array(owner, dtype=int)
        self.combos = np.array(combos, dtype=float) if combos else np.zeros((0, 0))
        self.constants = len(self.elements)
        self.ev_rate = 2.0 ** -cfg.k_pem_ev       # the evidence coefficients' slower steps
        size = len(owner)
        self.state = self.elements[self.owner] // m   # psi row r gets e_j phi_r at state i
        self.obs = self.elements[self.owner] % m
        self.blocks = [np.flatnonzero(self.obs == j) for j in range(m) if (self.obs == j).any()]
        self.block_channel = [int(self.obs[B[0]]) for B in self.blocks]
        self.k_mu, self.t0 = cfg.k_pem_mu, cfg.pem_t0
        self.every = cfg.pem_every
        every_shift = cfg.pem_every.bit_length() - 1
        self.lam = 1.0 - 2.0 ** -(cfg.k_pem_lambda - every_shift)   # D steps' forgetting
        self.ridge = 2.0 ** -cfg.k_pem_ridge
        self.warmup, self.outlier = cfg.pem_warmup, cfg.pem_outlier
        self.step_max = cfg.pem_step_max * cfg.pem_every
        # a step towards a zero gain is scaled by this
        self.fall = 1.0 - 2.0 ** -cfg.k_pem_fall if cfg.k_pem_fall else 1.0
        self.phase = np.arange(m) % cfg.pem_every if cfg.pem_stagger else np.zeros(m, dtype=int)
        self.psi = np.zeros((size, n))            # d xh / d K_el of the prior
        self._pending = np.zeros((size, n))       # the same for the last posterior
        self.norm = np.zeros((size, size))        # running Psi Psi^T
        self.var_e: np.ndarray | None = None      # running innovation variance per channel
        self.grad = np.zeros(size)                # g summed since each block's last step
        self.e2_sum = np.zeros(m)                 # e^2 summed since each channel's last update
        self.steps = 0
        self._rows = np.arange(size)
        self._eye_n = np.eye(n)

    @property
    def posterior_psi(self) -> np.ndarray:
        """d x / dK_el of the last posterior, which the next ``predict`` carries on."""
        return self._pending

    def predict(self, J: np.ndarray) -> None:
        """Carry the sensitivities to the new prior ``xh = f(x)``; J the sensitivity transition."""
        self.psi = self._pending @ J.T

    def step(self, e: np.ndarray, K: np.ndarray, parity: np.ndarray, since_teacher: int | None,
             phi: np.ndarray | None = None, sign: np.ndarray | None = None):
        """One observed step: e the innovation, K (n x m) the gain this step used, parity
        the read-out sign of each adapted element. ``since_teacher`` is None during the
        teacher phase (sensitivities and normaliser only), else the steps since it ended.
        ``phi`` the evidence regressors of this step's gain (with evidence coefficients).
        ``sign`` each adapted element's gain sign in the parity frame (+1 where the top of
        its box is above zero, else -1): a constant's step against it is scaled by
        1 - 2^-k_pem_fall (None: no box yet, no scaling).
        Returns the change of the decoder constants of the adapted elements (then of the
        evidence coefficients), or None on a
        step where no channel's block step is due (never when pem_every is 1)."""
        parity = parity[self.owner]
        Psi = self.psi @ self.H.T                  # d(H xh)/dK_el, one row per element
        g = parity * (Psi @ e)                     # in the decoder constants' frame
        self.steps += 1
        due = np.asarray(self.steps % self.every == self.phase)   # per channel
        e2 = e * e
        var_e = self._statistics(Psi, e2, due)
        learn = since_teacher is not None and self.steps > self.warmup
        if learn and not np.any(e2 > self.outlier ** 2 * var_e):
            self.grad += g
        d = None
        if due.any():
            d = np.zeros(len(self.owner))
            if since_teacher is not None and learn:
                self._block_steps(d, due, parity, since_teacher, sign)
        # d x / dK of the posterior x = xh + K e, with the gain this step used
        rows = self.psi @ (self._eye_n - K @ self.H).T
        reg = e[self.obs]
        if len(self.owner) > self.constants:      # an evidence coefficient's row: e phi . row
            assert phi is not None, "evidence coefficients need their regressors"
            reg = reg.copy()
            reg[self.constants:] *= self.combos @ phi
        rows[self._rows, self.state] += reg
        self._pending = rows
        return d

    def _statistics(self, Psi: np.ndarray, e2: np.ndarray, due: np.ndarray) -> np.ndarray:
        """The due channels' innovation variance (from the mean e^2 since their last
        update) and normaliser blocks (from this step's Psi); returns the variance."""
        lam = self.lam
        self.e2_sum += e2
        if self.var_e is None:
            var_e = e2.copy()
        else:
            var_e = self.var_e
            mean = self.e2_sum[due] * (1.0 / self.every)     # a shift: D is a power of two
            var_e[due] = lam * var_e[due] + (1.0 - lam) * mean
        self.var_e = var_e
        self.e2_sum[due] = 0.0
        if due.any():
            outer = Psi @ Psi.T
            for B, j in zip(self.blocks, self.block_channel, strict=True):
                if due[j]:
                    ix = np.ix_(B, B)
                    self.norm[ix] = lam * self.norm[ix] + (1.0 - lam) * outer[ix]
        return var_e

    def _block_steps(self, d: np.ndarray, due: np.ndarray, parity: np.ndarray,
                     since_teacher: int, sign: np.ndarray | None) -> None:
        """Into d: the due blocks' guarded Gauss-Newton steps on the summed gradient, a
        constant's step towards a zero gain scaled by 1 - 2^-k_pem_fall (``step``'s sign)."""
        mu = 2.0 ** -self.k_mu
        if self.t0:                                # a power-of-two 1/t start: no division
            mu = max(mu, pow2_reciprocal(since_teacher + self.t0))
        for B, j in zip(self.blocks, self.block_channel, strict=True):
            if due[j]:
                N = self.norm[np.ix_(B, B)] * np.outer(parity[B], parity[B])
                ridge = self.ridge * np.trace(N) / len(B)
                d[B] = mu * block_solve(N + ridge * np.eye(len(B)), self.grad[B], ridge)
                self.grad[B] = 0.0
        d[self.constants:] *= self.ev_rate
        if sign is not None and self.fall != 1.0:
            c = d[:self.constants]
            c[c * sign < 0] *= self.fall
        np.clip(d, -self.step_max, self.step_max, out=d)

    def skip(self) -> None:
        """A step without an observation: the posterior is the prior."""
        self._pending = self.psi
