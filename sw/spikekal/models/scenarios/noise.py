"""Noise helpers shared by the scenario generators: per-step schedules and Gaussian draws."""
from __future__ import annotations

import numpy as np


def step_schedule(T: int, noise_step: bool, step_at: float, factor: float) -> np.ndarray:
    """Per-step multiplier of a covariance: 1 before ``step_at * T``, ``factor`` from then on."""
    scale = np.ones(T)
    if noise_step:
        scale[int(round(step_at * T)):] = factor
    return scale


def scheduled(cov: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """T x k x k per-step covariances ``scale[t] * cov``."""
    return scale[:, None, None] * cov[None, :, :]


def psd_sqrt(cov: np.ndarray) -> np.ndarray:
    """A matrix L with L L^T = cov, for any symmetric positive semi-definite cov (zero allowed)."""
    vals, vecs = np.linalg.eigh(cov)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


def gaussian_draws(rng: np.random.Generator, cov_per_step: np.ndarray) -> np.ndarray:
    """One zero-mean Gaussian vector per step with that step's covariance (T x k)."""
    T, k, _ = cov_per_step.shape
    white = rng.standard_normal((T, k))
    out = np.empty((T, k))
    # Covariances change only at the noise step, so factor each distinct one once.
    start = 0
    while start < T:
        stop = start + 1
        while stop < T and np.array_equal(cov_per_step[stop], cov_per_step[start]):
            stop += 1
        out[start:stop] = white[start:stop] @ psd_sqrt(cov_per_step[start]).T
        start = stop
    return out
