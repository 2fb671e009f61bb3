"""The linear state-space model the filters use (a prior mean f(x) = F x, its Jacobian F,
and H), and the constant-velocity matrices the uav scenario and a user's CSV build it
from. The nonlinear models of model files are ``spikekal.models.scenarios.nonlinear``'s.
"""
from __future__ import annotations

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
