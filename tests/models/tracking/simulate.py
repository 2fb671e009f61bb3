"""Tracks the tracking tests share: a motion model driven by white noise, a turning target."""
from __future__ import annotations

import numpy as np

from spikekal.models.tracking import motion


def simulate(model: str, q: float, r: float, dt: float, steps: int, seed: int, axes: int = 1):
    """Positions of ``model`` driven by white noise of density q, plus N(0, r^2)."""
    rng = np.random.default_rng(seed)
    F = motion.transition(model, dt, axes)
    Q = motion.process_noise(model, dt, [q] * axes)
    L = np.linalg.cholesky(Q + 1e-30 * np.eye(len(Q)))
    x = np.zeros(len(F))
    x[axes:2 * axes] = 50.0
    out = np.empty((steps, axes))
    for t in range(steps):
        x = F @ x + L @ rng.standard_normal(len(F))
        out[t] = x[:axes] + r * rng.standard_normal(axes)
    return out


def turning_track(steps: int, seed: int, sigma: float = 15.0):
    """(truth, observations): a target at 60 m/s turning at 3 deg/s for the middle third
    of the run, 1 s steps, observed with N(0, sigma^2) per axis."""
    rng = np.random.default_rng(seed)
    heading, pos = 0.0, np.zeros(2)
    truth = np.empty((steps, 2))
    for k in range(steps):
        if steps // 3 <= k < 2 * steps // 3:
            heading += np.radians(3.0)
        pos = pos + 60.0 * np.array([np.cos(heading), np.sin(heading)])
        truth[k] = pos
    return truth, truth + sigma * rng.standard_normal(truth.shape)


def track_csv(path, t, xy, truth):
    """A CSV of columns t, E, N, true_E, true_N."""
    lines = ["t,E,N,true_E,true_N"] + [f"{a:g},{b[0]:.6f},{b[1]:.6f},{c[0]:.6f},{c[1]:.6f}"
                                       for a, b, c in zip(t, xy, truth, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def sparse_track_csv(path, seed: int, steps: int = 1500):
    """A CSV of the turning target seen every 1-8 s (drawn with seed 100 + seed) on a
    1 s grid: about 80 % of the grid's steps are missed frames."""
    truth, obs = turning_track(steps, seed=seed)
    keep = np.cumsum(np.random.default_rng(100 + seed).integers(1, 9, size=steps))
    keep = np.concatenate([[0], keep[keep < steps]])
    return track_csv(path, keep * 1.0, obs[keep], truth[keep])

