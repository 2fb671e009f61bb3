"""Kinematic motion models for tracking, per axis and for several axes.

- ``cv``, constant velocity: state (position, velocity), white-noise acceleration of
  spectral density q^2 (q in m/s^2/sqrt(Hz) for positions in metres).
- ``ca``, constant acceleration: state (position, velocity, acceleration), white-noise
  jerk of density q^2 (Bar-Shalom, Li and Kirubarajan 2001, 6.2.2 and 6.3.3).

Both are the exact discretisation of the continuous model over a step dt, so k steps
of dt are one step of k dt: a missed frame on a time grid predicts exactly as a longer
step would. A multi-axis state is ordered by derivative (positions..., velocities...,
accelerations...), as ``spikekal.models.scenarios.models.constant_velocity`` orders it.
"""
from __future__ import annotations

import math

import numpy as np

MODELS = ("cv", "ca")
ORDER = {"cv": 2, "ca": 3}      # states per axis
# The derivatives' state-name prefixes (a position X: velocity VX, acceleration AX).
DERIVATIVES = (("V", "velocity"), ("A", "acceleration"))


def axis_transition(model: str, dt: float) -> np.ndarray:
    """F of one axis."""
    d = ORDER[model]
    F = np.eye(d)
    for i in range(d):
        for j in range(i + 1, d):
            F[i, j] = dt ** (j - i) / math.factorial(j - i)
    return F


def axis_noise(model: str, dt: float) -> np.ndarray:
    """Q of one axis for q = 1: the white noise of the highest derivative integrated over
    the step, Q_ij = dt^(2d-1-i-j) / ((d-1-i)! (d-1-j)! (2d-1-i-j))."""
    d = ORDER[model]
    Q = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            a, b = d - 1 - i, d - 1 - j
            Q[i, j] = dt ** (a + b + 1) / (math.factorial(a) * math.factorial(b) * (a + b + 1))
    return Q


def transition(model: str, dt: float, axes: int) -> np.ndarray:
    """F of ``axes`` independent axes, state ordered by derivative."""
    return np.kron(axis_transition(model, dt), np.eye(axes))


def process_noise(model: str, dt: float, q) -> np.ndarray:
    """Q of independent axes with noise densities q (one per axis), ordered by derivative."""
    q = np.atleast_1d(np.asarray(q, dtype=float))
    return np.kron(axis_noise(model, dt), np.diag(q ** 2))


def observation(model: str, axes: int) -> np.ndarray:
    """H: the positions."""
    return np.hstack([np.eye(axes), np.zeros((axes, (ORDER[model] - 1) * axes))])


def state_names(model: str, positions) -> tuple[str, ...]:
    """Names of the states: X, Y, then VX, VY, then AX, AY."""
    prefixes = ("",) + tuple(prefix for prefix, _ in DERIVATIVES[:ORDER[model] - 1])
    return tuple(p + name for p in prefixes for name in positions)
