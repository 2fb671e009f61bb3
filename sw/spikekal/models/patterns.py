"""Structural patterns of matrices: which entries are zero, +-1, a constant or a variable,
and the patterns of their products and sums.

A compiler that knows every constant skips a product with a structural zero, turns a
product with +-1 into an addition and folds a product of constants; the operation counts
(``spikekal.analysis.opcount``) and the fixed-point program (which covariance entries
are variables at all) both follow these patterns. ``covariance_pattern`` is the KF/EKF
covariance's pattern at its fixed point under predict and update.
"""
from __future__ import annotations

import numpy as np

ZERO, ONE, CONST, VAR = 0, 1, 2, 3


def pattern(M, variable: bool = False) -> np.ndarray:
    """The pattern of a numeric matrix (``variable``: every nonzero entry is a variable)."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if variable:
        return np.where(M != 0, VAR, ZERO)
    return np.where(M == 0, ZERO, np.where(np.abs(M) == 1, ONE, CONST))


def variable(shape) -> np.ndarray:
    """A dense matrix of variables."""
    return np.full(shape, VAR)


def mul(A: np.ndarray, B: np.ndarray, symmetric: bool = False) -> tuple[np.ndarray, int]:
    """(pattern of A @ B, multiply-accumulates); ``symmetric``: only i <= k is computed."""
    n, m = A.shape[0], B.shape[1]
    C = np.zeros((n, m), dtype=int)
    macs = 0
    for i in range(n):
        for k in range(m):
            if symmetric and k < i:
                C[i, k] = C[k, i]
                continue
            for a, b in zip(A[i], B[:, k], strict=True):
                if a == ZERO or b == ZERO:
                    continue
                C[i, k] = max(C[i, k], VAR if VAR in (a, b) else CONST)
                if VAR in (a, b) and ONE not in (a, b):
                    macs += 1
    return C, macs


def add(*patterns: np.ndarray) -> np.ndarray:
    """Pattern of a sum (additions are not counted)."""
    out = np.zeros_like(patterns[0])
    for p in patterns:
        out = np.where(out == ZERO, p,
                       np.where(p == ZERO, out, np.maximum(np.maximum(out, p), CONST)))
    return out


def transition_pattern(scenario) -> np.ndarray:
    """The pattern of the KF/EKF's transition: F's, or the Jacobian's nonzeros as variables
    for a nonlinear model (taken at a generic state, the start plus one)."""
    if scenario.nonlinear:
        x = np.asarray(scenario.x0, dtype=float) + 1.0
        return pattern(scenario.model.jacobian(x), variable=True)
    return pattern(scenario.model.F)


def gain_pattern(n: int, m: int, gain_elements) -> np.ndarray:
    """K's pattern: a variable at each gain element, zero elsewhere."""
    K = np.zeros(n * m, dtype=int)
    K[list(gain_elements)] = VAR
    return K.reshape(n, m)


def covariance_pattern(scenario, gain_elements) -> np.ndarray:
    """P's pattern: P0's nonzeros, grown by predict (F P F^T + Q) and the Joseph-form
    update ((I - K H) P (I - K H)^T + K R K^T) until it no longer changes."""
    n, m = scenario.n, scenario.m
    F, H = transition_pattern(scenario), pattern(scenario.H)
    Q, R = pattern(scenario.Q), pattern(scenario.R)
    K = gain_pattern(n, m, gain_elements)
    IKH = add(pattern(np.eye(n)), mul(K, H)[0])
    P = pattern(scenario.P0, variable=True)
    for _ in range(2 * n + 2):                      # the pattern reaches its fixed point
        predicted = add(mul(mul(F, P)[0], F.T, symmetric=True)[0], Q)
        updated = add(mul(mul(IKH, predicted)[0], IKH.T, symmetric=True)[0],
                      mul(mul(K, R)[0], K.T, symmetric=True)[0])
        P_next = add(P, updated)
        if np.array_equal(P_next, P):
            break
        P = P_next
    return P
