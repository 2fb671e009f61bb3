"""``linear``: constant-velocity motion in the plane (paper eq. 11-12), positions observed.

Option ``axes`` (1-3, default 2, the paper's plane) sets the number of axes, so n = 2 axes
and m = axes: the scaling study of the firmware's cost (docs/firmware.md) uses it. The
per-axis noise levels repeat the plane's (X's, Y's, X's).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.models import (LinearModel, constant_velocity,
                                              white_noise_acceleration)
from spikekal.models.scenarios.noise import gaussian_draws, scheduled, step_schedule

DEFAULTS: dict[str, Any] = {  # parameter -> value (floats, ints, tuples)
    "dt": 0.01,            # 10 ms (paper)
    "steps": 3000,         # 30 s (paper)
    "q": (1.5, 1.75),      # white-noise acceleration intensity per axis, (m/s^2)/sqrt(Hz)
    "r": (1.6, 1.45),      # observation noise std per axis, m
    "p0": 3.0,             # std of the true initial position around 0, m
    "v0": 3.0,             # std of the true initial velocity around 0, m/s
    "q_mismatch": 0.3,     # filters' Q = q_mismatch * true Q
    "r_mismatch": 3.0,     # filters' R = r_mismatch * true R
    "noise_step": False,   # the noise changes at step_at * steps
    "step_at": 0.5,
    "step_q": 10.0,        # true Q multiplied by this from the step on
    "step_r": 1.0,         # true R multiplied by this from the step on
    "burn_in": 300,        # 3 s excluded from the after-convergence figures
    "axes": 2,             # 1-3 axes of motion (the paper: 2)
}
AXIS_NAMES = ("X", "Y", "Z")


def build(rng: np.random.Generator, p: dict) -> Scenario:
    """Simulate one run with parameters ``p`` (DEFAULTS merged with the caller's options)."""
    dt, T, a = p["dt"], p["steps"], p["axes"]
    q = np.resize(np.broadcast_to(np.asarray(p["q"], dtype=float), (2,)), a)
    r = np.resize(np.broadcast_to(np.asarray(p["r"], dtype=float), (2,)), a)
    model = LinearModel(constant_velocity(dt, a), np.hstack([np.eye(a), np.zeros((a, a))]))
    Q0 = white_noise_acceleration(dt, q)
    R0 = np.diag(r ** 2)
    Q_true = scheduled(Q0, step_schedule(T, p["noise_step"], p["step_at"], p["step_q"]))
    R_true = scheduled(R0, step_schedule(T, p["noise_step"], p["step_at"], p["step_r"]))

    x = np.concatenate([p["p0"] * rng.standard_normal(a), p["v0"] * rng.standard_normal(a)])
    w = gaussian_draws(rng, Q_true)
    v = gaussian_draws(rng, R_true)
    truth = np.empty((T, 2 * a))
    for t in range(T):
        x = model.F @ x + w[t]
        truth[t] = x
    obs = truth @ model.H.T + v
    return Scenario(
        name="linear", dt=dt, model=model,
        state_names=AXIS_NAMES[:a] + tuple("V" + n.lower() for n in AXIS_NAMES[:a]),
        Q=p["q_mismatch"] * Q0, R=p["r_mismatch"] * R0, Q_true=Q_true, R_true=R_true,
        x0=np.zeros(2 * a), P0=np.diag([p["p0"] ** 2] * a + [p["v0"] ** 2] * a),
        truth=truth, obs=obs, reported=tuple(range(2 * a)), burn_in=p["burn_in"], params=dict(p))
