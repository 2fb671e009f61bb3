"""``uav``: a synthetic stand-in for the paper's UAV tracking data (not public).

A manoeuvring target in image pixels - straight legs, coordinated turns and speed changes,
each leg a few seconds long, turning back towards the image centre when far from it - seen
by a detector with Gaussian pixel noise, occasional gross outliers and missed frames (NaN
rows: predict-only steps). Past 60 % of the way to an image border every leg is a turn
back towards the centre, so the target stays roughly in the picture. The filters use the
constant-velocity model, which is not how the target moves, so there is no true Q: the
oracle's Q is the white-noise-acceleration Q whose per-axis intensity minimises that
axis's position MSE of a constant-velocity KF on this run's truth (a grid search: the best
fixed-noise CV KF given that R), and its R is the detector's true error variance (inliers
and outliers together). It is not a bound for a filter whose gain varies over the run.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.models import (LinearModel, constant_velocity,
                                              white_noise_acceleration)
from spikekal.models.scenarios.noise import scheduled, step_schedule

DEFAULTS: dict[str, Any] = {  # parameter -> value (floats, ints, tuples)
    "dt": 0.033,           # 33 ms (paper)
    "steps": 3030,         # 100 s (paper)
    "image": (1920.0, 1080.0),
    "speed": (40.0, 160.0),        # px/s range of leg speeds
    "turn_rate": (0.2, 0.9),       # rad/s range of turn legs
    "accel": (10.0, 40.0),         # px/s^2 range of speed-change legs
    "leg": (1.5, 5.0),             # s, leg duration range
    "vertical_scale": 0.6,         # vertical motion smaller than horizontal (camera view)
    "return_at": 0.6,              # beyond this fraction of the half-image, legs turn back
    "r": (3.2, 1.9),               # detector pixel noise std (horizontal, vertical)
    "outlier_prob": 0.02,          # fraction of detections that are gross outliers
    "outlier_std": 15.0,           # px, std of an outlier's error
    "miss_prob": 0.03,             # fraction of missed frames
    "q_mismatch": 0.3,
    "r_mismatch": 3.0,
    "noise_step": False,
    "step_at": 0.5,
    "step_q": 1.0,                 # must stay 1: the motion is not generated from Q
    "step_r": 4.0,                 # detector noise variance x4 (std x2) from the step on
    "burn_in": 90,                 # 3 s
}


def _trajectory(rng: np.random.Generator, p: dict) -> np.ndarray:
    """True pixel positions and velocities (T x 4: h, v, vh, vv), integrated per frame."""
    dt, T = p["dt"], p["steps"]
    centre = np.asarray(p["image"]) / 2
    pos = centre + rng.uniform(-0.2, 0.2, 2) * np.asarray(p["image"])
    heading = rng.uniform(-np.pi, np.pi)
    speed = rng.uniform(*p["speed"])
    truth = np.empty((T, 4))
    t = 0
    while t < T:
        length = max(1, int(round(rng.uniform(*p["leg"]) / dt)))
        kind = rng.choice(["straight", "turn", "speed"])
        off_centre = np.abs(pos - centre) / centre          # 1 = at the image border
        if off_centre.max() > p["return_at"]:
            kind = "turn"                                   # head back into the picture
        turn, accel = 0.0, 0.0
        if kind == "turn":
            towards = (centre - pos) / np.array([1.0, p["vertical_scale"]])   # in heading space
            to_centre = np.arctan2(towards[1], towards[0]) - heading
            side = np.sign(np.sin(to_centre)) or 1.0
            turn = side * rng.uniform(*p["turn_rate"])
        elif kind == "speed":
            target = rng.uniform(*p["speed"])
            accel = np.sign(target - speed) * rng.uniform(*p["accel"])
        for _ in range(min(length, T - t)):
            heading += turn * dt
            speed = float(np.clip(speed + accel * dt, *p["speed"]))
            vel = speed * np.array([np.cos(heading), p["vertical_scale"] * np.sin(heading)])
            pos = pos + vel * dt
            truth[t] = [pos[0], pos[1], vel[0], vel[1]]
            t += 1
    return truth


# tuned on seeds 100-109 (docs/spikekal.md); k_pem_fall on 100-119 (docs/decisions.md)
NETWORK = {"k_pem_mu": 8, "k_pem_ridge": 15, "k_pem_fall": 1}
Q_GRID = np.logspace(-1, 3, 49)     # candidate WNA intensities for the oracle, px/s^2/sqrt(Hz)


def best_cv_intensity(truth, obs, r_var, dt, x0, p0_diag) -> np.ndarray:
    """Per axis, the grid intensity q whose CV KF has the least position MSE against truth.

    Each axis is an independent 2-state KF (Q and R are diagonal per axis), so every
    (axis, candidate) pair runs at once as arrays of shape (2, len(Q_GRID)).
    """
    q2 = Q_GRID[None, :] ** 2 * np.ones((2, 1))
    q11, q12, q22 = q2 * dt ** 3 / 3, q2 * dt ** 2 / 2, q2 * dt
    x = np.repeat(x0[:2, None], Q_GRID.size, axis=1)
    v = np.repeat(x0[2:, None], Q_GRID.size, axis=1)
    p11 = np.repeat(p0_diag[:2, None], Q_GRID.size, axis=1)
    p22 = np.repeat(p0_diag[2:, None], Q_GRID.size, axis=1)
    p12 = np.zeros_like(p11)
    sq_err = np.zeros_like(p11)
    for t in range(obs.shape[0]):
        x = x + dt * v
        p11, p12, p22 = p11 + 2 * dt * p12 + dt * dt * p22 + q11, p12 + dt * p22 + q12, p22 + q22
        if not np.isnan(obs[t, 0]):
            s = p11 + r_var[t][:, None]
            k1, k2 = p11 / s, p12 / s
            e = obs[t][:, None] - x
            x, v = x + k1 * e, v + k2 * e
            p11, p12, p22 = (1 - k1) * p11, (1 - k1) * p12, p22 - k2 * p12
        sq_err += (x - truth[t, :2, None]) ** 2
    return Q_GRID[np.argmin(sq_err, axis=1)]


def build(rng: np.random.Generator, p: dict) -> Scenario:
    """Simulate one run with parameters ``p``."""
    dt, T = p["dt"], p["steps"]
    model = LinearModel(constant_velocity(dt), np.hstack([np.eye(2), np.zeros((2, 2))]))
    truth = _trajectory(rng, p)

    r = np.broadcast_to(np.asarray(p["r"], dtype=float), (2,))
    r_scale = step_schedule(T, p["noise_step"], p["step_at"], p["step_r"])
    err = rng.standard_normal((T, 2)) * r * np.sqrt(r_scale)[:, None]
    outlier = rng.random(T) < p["outlier_prob"]
    err[outlier] = rng.standard_normal((int(outlier.sum()), 2)) * p["outlier_std"]
    obs = truth[:, :2] + err
    obs[rng.random(T) < p["miss_prob"]] = np.nan

    pout = p["outlier_prob"]
    r_var = (1 - pout) * r_scale[:, None] * r ** 2 + pout * p["outlier_std"] ** 2   # T x 2
    R0 = np.diag(r_var[0])
    R_true = np.stack([np.diag(row) for row in r_var])

    seen = obs[~np.isnan(obs[:, 0])]
    first = seen[0] if len(seen) else np.asarray(p["image"]) / 2
    vmax = p["speed"][1]
    x0 = np.concatenate([first, np.zeros(2)])
    P0 = np.diag([R0[0, 0], R0[1, 1], vmax ** 2, (p["vertical_scale"] * vmax) ** 2])

    q_best = best_cv_intensity(truth, obs, r_var, dt, x0, np.diag(P0))
    Q0 = white_noise_acceleration(dt, q_best)
    Q_true = scheduled(Q0, np.ones(T))
    params = dict(p, q_oracle=tuple(float(v) for v in q_best))
    return Scenario(
        name="uav", state_names=("Horizontal", "Vertical", "Vh", "Vv"), dt=dt, model=model,
        Q=p["q_mismatch"] * Q0, R=p["r_mismatch"] * R0, Q_true=Q_true, R_true=R_true,
        x0=x0, P0=P0, truth=truth, obs=obs, reported=(0, 1), burn_in=p["burn_in"],
        params=params, network=dict(NETWORK))
