"""``lorenz``: the chaotic Lorenz system (paper eq. 13), only X1 observed.

The truth is the exact flow (RK4 with fine sub-steps) plus Gaussian process noise per
step; the filters use the 5-term Taylor discretisation of A(x) (models.LorenzModel).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.models import LorenzModel, lorenz_flow
from spikekal.models.scenarios.noise import gaussian_draws, scheduled, step_schedule

DEFAULTS: dict[str, Any] = {  # parameter -> value (floats, ints, tuples)
    "dt": 0.01,            # 10 ms (paper)
    "steps": 3000,         # 30 s (paper)
    "substeps": 10,        # RK4 steps per filter step for the truth
    "q": 0.18,             # process noise std per state and step
    "r": 0.45,             # observation noise std of X1
    "x_init": (1.0, 1.0, 1.0),
    "init_spread": 1.0,    # std of the true start around x_init
    "q_mismatch": 0.3,
    "r_mismatch": 3.0,
    "noise_step": False,
    "step_at": 0.5,
    "step_q": 10.0,
    "step_r": 1.0,
    "burn_in": 300,
}


def build(rng: np.random.Generator, p: dict) -> Scenario:
    """Simulate one run with parameters ``p``."""
    dt, T = p["dt"], p["steps"]
    model = LorenzModel(dt)
    Q0 = float(p["q"]) ** 2 * np.eye(3)
    R0 = np.array([[float(p["r"]) ** 2]])
    Q_true = scheduled(Q0, step_schedule(T, p["noise_step"], p["step_at"], p["step_q"]))
    R_true = scheduled(R0, step_schedule(T, p["noise_step"], p["step_at"], p["step_r"]))

    x_init = np.asarray(p["x_init"], dtype=float)
    x = x_init + p["init_spread"] * rng.standard_normal(3)
    w = gaussian_draws(rng, Q_true)
    v = gaussian_draws(rng, R_true)
    truth = np.empty((T, 3))
    for t in range(T):
        x = lorenz_flow(x, dt, p["substeps"]) + w[t]
        truth[t] = x
    obs = truth @ model.H.T + v
    return Scenario(
        name="lorenz", state_names=("X1", "X2", "X3"), dt=dt, model=model,
        Q=p["q_mismatch"] * Q0, R=p["r_mismatch"] * R0, Q_true=Q_true, R_true=R_true,
        x0=x_init.copy(), P0=max(p["init_spread"], 1e-3) ** 2 * np.eye(3),
        truth=truth, obs=obs, reported=(0, 1, 2), burn_in=p["burn_in"], params=dict(p))
