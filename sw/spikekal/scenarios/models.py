"""State-space models the filters use: a prior mean f(x), its Jacobian F(x), and H.

``LinearModel`` covers the constant-velocity scenarios (f(x) = F x); ``LorenzModel`` is the
paper's state-dependent Lorenz matrix A(x), discretised by a 5-term Taylor series
(algorithm.md), with the exact Jacobian of f(x) = F(x) x for the EKF.
"""
from __future__ import annotations

import math

import numpy as np


def constant_velocity(dt: float, axes: int = 2) -> np.ndarray:
    """Transition matrix of a constant-velocity model, state order (positions..., velocities...)."""
    F = np.eye(2 * axes)
    F[:axes, axes:] = dt * np.eye(axes)
    return F


def white_noise_acceleration(dt: float, q) -> np.ndarray:
    """Process covariance q_i^2 [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis i, state order as above."""
    q = np.atleast_1d(np.asarray(q, dtype=float))
    axes = q.size
    Q = np.zeros((2 * axes, 2 * axes))
    for i, qi in enumerate(q):
        p, v = i, axes + i
        Q[p, p] = qi ** 2 * dt ** 3 / 3
        Q[p, v] = Q[v, p] = qi ** 2 * dt ** 2 / 2
        Q[v, v] = qi ** 2 * dt
    return Q


class LinearModel:
    """x_t = F x_{t-1} + w, y_t = H x_t + v."""

    def __init__(self, F: np.ndarray, H: np.ndarray):
        self.F = np.asarray(F, dtype=float)
        self.H = np.asarray(H, dtype=float)
        self.m, self.n = self.H.shape

    def f(self, x: np.ndarray) -> np.ndarray:
        """Prior mean F x."""
        return self.F @ x

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """The (constant) transition matrix."""
        return self.F


# Lorenz system (paper eq. 13): dx/dt = A(x) x with A(x) = A0 + x1 * B.
SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0
LORENZ_A0 = np.array([[-SIGMA, SIGMA, 0.0], [RHO, -1.0, 0.0], [0.0, 0.0, -BETA]])
LORENZ_B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
TAYLOR_TERMS = 5


def lorenz_flow(x: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """The true flow over dt by ``substeps`` classical RK4 steps (plain floats, for speed)."""
    h = dt / substeps
    a, b, c = float(x[0]), float(x[1]), float(x[2])

    def field(a, b, c):
        return SIGMA * (b - a), a * (RHO - c) - b, a * b - BETA * c

    for _ in range(substeps):
        k1 = field(a, b, c)
        k2 = field(a + 0.5 * h * k1[0], b + 0.5 * h * k1[1], c + 0.5 * h * k1[2])
        k3 = field(a + 0.5 * h * k2[0], b + 0.5 * h * k2[1], c + 0.5 * h * k2[2])
        k4 = field(a + h * k3[0], b + h * k3[1], c + h * k3[2])
        a += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        b += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        c += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    return np.array([a, b, c])


class LorenzModel:
    """Filters' Lorenz model: f(x) = F(x) x, F(x) = I + sum_{j=1..5} (A(x) dt)^j / j!."""

    def __init__(self, dt: float):
        self.dt = dt
        self.H = np.array([[1.0, 0.0, 0.0]])
        self.m, self.n = self.H.shape
        self._dM = LORENZ_B * dt                     # d(A(x) dt)/dx1
        self._inv_factorial = [1.0 / math.factorial(j) for j in range(TAYLOR_TERMS + 1)]

    def transition(self, x: np.ndarray) -> np.ndarray:
        """F(x), the truncated matrix exponential of A(x) dt (Horner form)."""
        M = (LORENZ_A0 + x[0] * LORENZ_B) * self.dt
        F = np.eye(3)
        for j in range(TAYLOR_TERMS, 0, -1):
            F = np.eye(3) + (M @ F) / j
        return F

    def f(self, x: np.ndarray) -> np.ndarray:
        """Prior mean F(x) x."""
        return self.transition(x) @ x

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d[F(x) x]/dx = F(x) + (dF/dx1 x) e1^T, since A depends on x1 only (dA/dx1 = B)."""
        M = (LORENZ_A0 + x[0] * LORENZ_B) * self.dt
        F = np.eye(3)
        dF = np.zeros((3, 3))
        power, dpower = np.eye(3), np.zeros((3, 3))   # M^j and d(M^j)/dx1
        for j in range(1, TAYLOR_TERMS + 1):
            dpower = dpower @ M + power @ self._dM
            power = power @ M
            F += power * self._inv_factorial[j]
            dF += dpower * self._inv_factorial[j]
        F[:, 0] += dF @ x
        return F
