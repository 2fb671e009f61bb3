"""State-space models the filters use: a prior mean f(x), its Jacobian F(x), and H.

``LinearModel`` covers the constant-velocity scenarios (f(x) = F x); ``LorenzModel`` is the
paper's state-dependent Lorenz matrix A(x), discretised by a 5-term Taylor series
(docs/reproduction.md), with the exact Jacobian of f(x) = F(x) x for the EKF.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def constant_velocity(dt: float, axes: int = 2) -> np.ndarray:
    """Transition matrix of a constant-velocity model, state order (positions..., velocities...)."""
    F = np.eye(2 * axes)
    F[:axes, axes:] = dt * np.eye(axes)
    return F


def white_noise_acceleration(dt: float, q) -> np.ndarray:
    """Process covariance q_i^2 [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis i, state order as
    above."""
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
    """x_t = F x_{t-1} + w, y_t = H x_t + v.

    Its transition does not depend on the state (``state_dependence`` is empty), and
    f(-x) = -f(x) makes every element of its gain even (``sign_symmetry`` None)."""

    state_dependence: tuple[int, ...] = ()
    sign_symmetry = None

    def __init__(self, F: ArrayLike, H: ArrayLike):
        self.F = np.asarray(F, dtype=float)
        self.H = np.asarray(H, dtype=float)
        self.m, self.n = self.H.shape

    def f(self, x: np.ndarray) -> np.ndarray:
        """Prior mean F x."""
        return self.F @ x

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """The (constant) transition matrix."""
        return self.F

    def sensitivity_jacobian(self, x: np.ndarray) -> np.ndarray:
        """The transition the gain sensitivities are carried with: F itself."""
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
    """Filters' Lorenz model: f(x) = F(x) x, F(x) = I + sum_{j=1..5} (A(x) dt)^j / j!.

    A(x) depends on x1 alone (``state_dependence``), and the flow is symmetric under
    (x1, x2, x3) -> (-x1, -x2, x3) (``sign_symmetry``; with H = [1, 0, 0] the gain of X3
    is then odd in that flip, the gains of X1 and X2 even: docs/spikekal.md)."""

    state_dependence = (0,)
    sign_symmetry = (-1.0, -1.0, 1.0)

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

    # Multiply-accumulates of the kernels as the firmware computes them (spikekal.analysis.opcount):
    # M = A(x) dt has 7 nonzero entries, 2 of them (+-dt x1) variable; dM/dx1 has 2.
    def prior_cost(self) -> int:
        """f(x) by Horner on vectors, v <- x + (M v) / j: per term dt x1 / j and M v."""
        return TAYLOR_TERMS * (7 + 1) + 1

    def jacobian_cost(self) -> int:
        """The EKF's F(x) and dF/dx1 by Horner on matrices, dF x, and the prior F(x) x."""
        return TAYLOR_TERMS * (7 * 3 + 2 * 3 + 7 * 3) + 9 + 9

    def sensitivity_jacobian_cost(self) -> int:
        """dt (rho - x3), dt x1 and dt x2 for I + dt Jf(x)."""
        return 3

    def sensitivity_jacobian(self, x: np.ndarray) -> np.ndarray:
        """I + dt Jf(x), Jf the Jacobian of the vector field: the first-order transition the
        gain sensitivities are carried with (the exact Jacobian of the 5-term series costs
        about ten times as much and changed no figure: docs/decisions.md)."""
        x1, x2, x3 = float(x[0]), float(x[1]), float(x[2])
        Jf = np.array([[-SIGMA, SIGMA, 0.0], [RHO - x3, -1.0, -x1], [x2, x1, -BETA]])
        return np.eye(3) + self.dt * Jf
