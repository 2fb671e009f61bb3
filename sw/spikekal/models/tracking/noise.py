"""Process and observation noise of a track, by maximum likelihood over the innovations.

Per axis and motion model (``spikekal.models.tracking.motion``: cv or ca), the Kalman
filter's innovations nu_t with covariances S_t give the exact Gaussian log-likelihood

    log L(q, r) = -1/2 sum_t (log 2 pi + log S_t + nu_t^2 / S_t),

summed over the observed steps after the first ``d`` (d states per axis: the filter
starts diffuse at the first observation, position known to r, the derivatives unknown,
and the first d innovations only fix the start; statsmodels calls the same thing the
log-likelihood burn). Q scales with q^2 and R with r^2, so with the ratio
lambda = q^2 / r^2 fixed, every S_t is r^2 times that of r = 1 and the best r^2 is the
mean of nu^2 / S: the likelihood is concentrated on lambda alone (Harvey 1989, 3.4),
maximised over a log grid of 10^-10..10^6 in lambda dt^(2d-1), refined around the best
point and finished by a parabola in log lambda. Every axis and every grid point runs in
one batched filter pass.

The model is chosen where the data say so: the one of largest likelihood summed over the
axes (cv and ca have the same number of parameters, so AIC and BIC choose alike).
Gated glitches (``spikekal.models.tracking.gating``) are left out as missed frames by the
caller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spikekal.models.tracking import motion

GRID = np.logspace(-10, 6, 33)         # lambda dt^(2d-1): from a straight line to a random walk
REFINE = np.logspace(-0.5, 0.5, 11)    # around the best grid point
DIFFUSE = 1e12                         # the start's derivative variance, in r^2 units


@dataclass(frozen=True)
class AxisNoise:
    """One axis: noise density q, observation std r, the log-likelihood at them."""

    q: float
    r: float
    loglik: float


@dataclass(frozen=True)
class NoiseFit:
    """The chosen model, per-axis q and r, and every candidate model's log-likelihood."""

    model: str
    q: tuple[float, ...]
    r: tuple[float, ...]
    loglik: float
    candidates: dict[str, float]
    observations: int                  # observed steps per axis in the likelihood


def concentrated_loglik(y: np.ndarray, dt: float, model: str, ratio: np.ndarray):
    """For each axis (columns of y, T x k; NaN: missed) and each ratio lambda (G values):
    (log-likelihood at the best r, that r^2, observations used), each k x G."""
    T, k = y.shape
    d = motion.ORDER[model]
    F = motion.axis_transition(model, dt)
    Q1 = motion.axis_noise(model, dt)
    G = len(ratio)
    lam = np.tile(np.asarray(ratio, dtype=float), k)                  # B = k * G
    ys = np.repeat(y, G, axis=1)                                      # T x B
    B = k * G
    x = np.zeros((B, d))
    P = np.zeros((B, d, d))
    started = np.zeros(B, dtype=bool)
    seen = np.zeros(B, dtype=np.int64)
    sum_log_s = np.zeros(B)
    sum_norm = np.zeros(B)
    start_var = np.array([1.0] + [DIFFUSE / dt ** (2 * i) for i in range(1, d)])
    Qb = lam[:, None, None] * Q1
    for t in range(T):
        x = x @ F.T
        P = F @ P @ F.T + Qb
        z = ys[t]
        obs = ~np.isnan(z)
        new = obs & ~started
        if new.any():
            x[new] = 0.0
            x[new, 0] = z[new]
            P[new] = np.diag(start_var)
            started |= new
            seen[new] += 1
        upd = obs & ~new
        if not upd.any():
            continue
        S = P[:, 0, 0] + 1.0
        nu = np.where(upd, np.nan_to_num(z) - x[:, 0], 0.0)
        K = P[:, :, 0] / S[:, None]
        x = x + np.where(upd[:, None], K * nu[:, None], 0.0)
        P = P - np.where(upd[:, None, None], K[:, :, None] * P[:, None, 0, :], 0.0)
        counted = upd & (seen >= d)
        sum_log_s += np.where(counted, np.log(S), 0.0)
        sum_norm += np.where(counted, nu * nu / S, 0.0)
        seen += upd
    n = np.maximum(seen - d, 0).astype(float)
    r2 = np.where(n > 0, sum_norm / np.maximum(n, 1), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ll = -0.5 * (n * math.log(2 * math.pi) + sum_log_s + n * np.log(r2) + n)
    return ll.reshape(k, G), r2.reshape(k, G), n.reshape(k, G)


def fit_model(y: np.ndarray, dt: float, model: str) -> tuple[list[AxisNoise], int]:
    """Per axis, the maximum-likelihood (q, r) of ``model``, and the observations used."""
    d = motion.ORDER[model]
    unit = dt ** (2 * d - 1)
    ll, _, _ = concentrated_loglik(y, dt, model, GRID / unit)
    best = GRID[np.nanargmax(np.where(np.isfinite(ll), ll, -np.inf), axis=1)]
    axes = []
    used = 0
    for j in range(y.shape[1]):
        ratios = best[j] * REFINE / unit
        llj, r2j, nj = concentrated_loglik(y[:, j:j + 1], dt, model, ratios)
        llj, r2j = llj[0], r2j[0]
        i = int(np.nanargmax(np.where(np.isfinite(llj), llj, -np.inf)))
        ratio = _parabola_peak(np.log(ratios), llj, i)
        ll_peak, r2_peak, _ = concentrated_loglik(y[:, j:j + 1], dt, model, np.array([ratio]))
        if np.isfinite(ll_peak[0, 0]) and ll_peak[0, 0] >= llj[i]:
            loglik, r2 = float(ll_peak[0, 0]), float(r2_peak[0, 0])
        else:
            ratio, loglik, r2 = float(ratios[i]), float(llj[i]), float(r2j[i])
        axes.append(AxisNoise(q=math.sqrt(ratio * r2), r=math.sqrt(r2), loglik=loglik))
        used = int(nj[0, 0])
    return axes, used


def _parabola_peak(u: np.ndarray, ll: np.ndarray, i: int) -> float:
    """exp of the vertex of the parabola through the best point and its neighbours (the
    best point itself at an edge of the refined grid)."""
    if i == 0 or i == len(u) - 1 or not np.all(np.isfinite(ll[i - 1:i + 2])):
        return float(np.exp(u[i]))
    a, b, c = ll[i - 1], ll[i], ll[i + 1]
    h = u[i] - u[i - 1]
    curvature = a - 2 * b + c
    if curvature >= 0:
        return float(np.exp(u[i]))
    return float(np.exp(u[i] + 0.5 * h * (a - c) / curvature))


def fit_noise(y: np.ndarray, dt: float, models=motion.MODELS) -> NoiseFit:
    """The model of largest likelihood among ``models`` and its per-axis (q, r).

    Each axis is fitted in units of its own spread and of the time step (so any scale
    the data and the time have within the filters' range works alike, and the batched
    filter's covariances stay far from overflow), then converted back: r scales with the
    spread s, q with s dt^-(2d-1)/2, the log-likelihood by -n log s."""
    y = np.asarray(y, dtype=float)
    with np.errstate(invalid="ignore"):
        scale = np.nanmax(y, axis=0) - np.nanmin(y, axis=0)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    fits = {}
    for model in models:
        axes, used = fit_model(y / scale, 1.0, model)
        rate = dt ** -(motion.ORDER[model] - 0.5)
        fits[model] = ([AxisNoise(q=a.q * s * rate, r=a.r * s, loglik=a.loglik - used * math.log(s))
                        for a, s in zip(axes, scale, strict=True)], used)
    candidates = {model: float(sum(a.loglik for a in axes)) for model, (axes, _) in fits.items()}
    model = max(candidates, key=lambda name: candidates[name])
    axes, used = fits[model]
    return NoiseFit(model=model, q=tuple(a.q for a in axes), r=tuple(a.r for a in axes),
                    loglik=candidates[model], candidates=candidates, observations=used)
