"""Fixed-point formats: the fraction bits of every quantity of the integer Spike-Kal.

Each quantity is a signed 32-bit word read as ``value = word / 2^q``. The formats
are fields of ``NetworkConfig`` (``q_*``); the ones whose range depends on the data
are derived before the run from what a compiler knows (the observations, P0, R, the
noise-free model run), each with a margin of 8 over that estimate; the others are
fixed by the NFU's field widths. ``fit`` then lowers the formats of the quantities
whose range the data set (the covariances across missed frames, the sensitivities and
the normaliser, driven by the innovations) where the float model's own run on the
observations would not fit them with that margin. ``fixed-point.md`` lists the measured
ranges beside these limits.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

MARGIN = 8.0          # headroom over a quantity's estimated peak
FRACTION_CAP = 24     # no quantity needs more fraction bits than the gains
INVERSE_FLOOR = -30   # det S of a track (s ~ 1e6 m^2, m = 2) needs q_s ~ -14
ADJUGATE_BITS = 15    # significant bits of the reciprocal's mantissa (executor.recip)


def fraction_bits(peak: float, cap: int = FRACTION_CAP, floor: int = 0) -> int:
    """The most fraction bits that keep MARGIN x ``peak`` inside a signed 32-bit word, at
    least ``floor`` (0: a peak past the word's range, infinite included, gets 0 and the
    program build then says which constant does not fit; a negative floor lets a
    quantity whose values are products of several covariances, det S, be held at a scale
    2^-q, its words then counting units of 2^-q)."""
    peak = float(peak)
    if not math.isfinite(peak):
        return floor
    peak = max(peak, 1e-9)
    return max(floor, min(cap, 31 - math.ceil(math.log2(MARGIN * peak)) - 1))


def state_peak(scenario) -> float:
    """The largest state magnitude known before the run: the observations, x0, the
    initial uncertainty and the noise-free model run from x0."""
    obs = np.asarray(scenario.obs, dtype=float)
    seen = np.abs(obs[np.isfinite(obs)])
    peak = max(float(seen.max()) if seen.size else 0.0, float(np.max(np.abs(scenario.x0))),
               float(np.sqrt(np.max(np.diag(scenario.P0)))))
    x = np.array(scenario.x0, dtype=float)
    with np.errstate(all="ignore"):
        for _ in range(scenario.T):
            x = scenario.model.f(x)
            if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e9:
                break
            peak = max(peak, float(np.max(np.abs(x))))
    return peak


def first_prediction(scenario):
    """(P1, S1): the first step's prior covariance P1 = J P0 J^T + Q and its S1 = H P1 H^T
    + R (inf past the float range)."""
    P0 = np.asarray(scenario.P0, dtype=float)
    H = np.asarray(scenario.H, dtype=float)
    with np.errstate(all="ignore"):
        J = np.asarray(scenario.model.jacobian(np.asarray(scenario.x0, dtype=float)),
                       dtype=float)
        P1 = J @ P0 @ J.T + np.asarray(scenario.Q, dtype=float)
        return P1, H @ P1 @ H.T + np.asarray(scenario.R, dtype=float)


def covariance_peak(scenario) -> float:
    """The largest covariance entry known before the run: P0 and R, and the first step's
    prior P1 and S1, which exceed them when P0's derivative variances are carried over a
    long step (a track's 5 s: P1's position variance gains dt^2 times the velocity's)."""
    P1, S1 = first_prediction(scenario)
    with np.errstate(all="ignore"):
        return float(max(np.max(np.diag(scenario.P0)) + np.max(np.diag(scenario.R)),
                         np.max(np.abs(P1)), np.max(np.abs(S1))))


def inverse_peak(scenario) -> float:
    """The largest entry expected of det(S) and P H^T adj(S) (m >= 2): from the first
    step's S = H P1 H^T + R, P1 = J P0 J^T + Q, by Hadamard's bound det S <= s^m (s its
    largest diagonal entry) and |adj| <= s^(m-1)."""
    P1, S1 = first_prediction(scenario)
    m = S1.shape[0]
    with np.errstate(all="ignore"):      # past the float range it is inf
        s = np.max(np.diag(S1))
        return float(max(s ** m, np.max(np.abs(P1 @ np.asarray(scenario.H, dtype=float).T))
                         * s ** (m - 1), s ** (m - 1)))


def adjugate_peak(scenario) -> float:
    """The largest entry expected of adj(S) (its cofactors, m >= 2): s^(m-1)."""
    _, S1 = first_prediction(scenario)
    with np.errstate(all="ignore"):
        return float(np.max(np.diag(S1)) ** (S1.shape[0] - 1))


def adjugate_bits(scenario, q_s: int, q_p: int) -> int:
    """The adjugate's format: the inverse's, as long as that resolves the adjugate's
    smallest expected entry (S >= R, so a cofactor is at least about r^(m-1), r R's
    smallest diagonal entry) to ADJUGATE_BITS significant bits, the reciprocal's mantissa;
    else (a large det S held at a scale, q_s < 0) the finest format holding its peak, but
    no finer than its entries are formed in (products of m - 1 covariances: S's own
    entries for m = 2). An adjugate rounded to a few bits is a gain off by as much (a
    track's 5 s S ~ 5e4 held at 2^14 gave K 6 % off)."""
    m = np.asarray(scenario.H).shape[0]
    r = float(np.min(np.diag(np.asarray(scenario.R, dtype=float))))
    if m < 2 or (r > 0 and r ** (m - 1) * 2.0 ** q_s >= 2.0 ** (ADJUGATE_BITS - 1)):
        return q_s
    return min(fraction_bits(adjugate_peak(scenario)), (m - 1) * q_p)


def model_points(scenario, every: int = 10) -> list[np.ndarray]:
    """States a nonlinear model is evaluated at before the run: x0, x0 +- the initial
    uncertainty, and every ``every``-th state of the noise-free model run from x0."""
    x = np.array(scenario.x0, dtype=float)
    spread = np.sqrt(np.diag(scenario.P0))
    points = [x.copy(), x + spread, x - spread]
    with np.errstate(all="ignore"):
        for t in range(scenario.T):
            x = scenario.model.f(x)
            if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e9:
                break
            if t % every == 0:
                points.append(x.copy())
    return points


def model_peak(scenario) -> float:
    """The largest magnitude of the model quantity's intermediates over ``model_points``:
    a TaylorModel's A(x) dt, F(x), its Jacobian and I + dt J_g(x); an ExpressionModel's
    product chains and values of f and its Jacobian (``kernels.expressions``)."""
    from spikekal.models.fixedpoint.kernels.expressions import model_peak as chains_peak
    from spikekal.models.scenarios.nonlinear import TaylorModel

    model, points = scenario.model, model_points(scenario)
    if isinstance(model, TaylorModel):
        return max(float(np.max(np.abs(M))) for x in points
                   for M in (model.A(x) * model.dt, model.transition(x), model.jacobian(x),
                             model.sensitivity_jacobian(x)))
    symbolic = model.symbolic
    expressions = list(symbolic.transition) + [e for row in symbolic.jacobian for e in row]
    return chains_peak(expressions, symbolic.states, points)


def derive(scenario) -> dict:
    """The data-dependent formats of a scenario's configuration (q_f: for a nonlinear
    model, from the range of its intermediates; a linear model's is the default)."""
    q_x = fraction_bits(state_peak(scenario))
    q_p = fraction_bits(covariance_peak(scenario))
    q_psi = max(0, q_x - 2)          # a sensitivity is about a state over a gain of 1/4 or more
    q_s = fraction_bits(inverse_peak(scenario), floor=INVERSE_FLOOR)
    out = {"q_x": q_x, "q_p": q_p, "q_psi": q_psi, "q_n": max(0, q_psi - 4),
           "q_s": q_s, "q_a": adjugate_bits(scenario, q_s, q_p)}
    if scenario.nonlinear:
        out["q_f"] = fraction_bits(model_peak(scenario))
    return out


def run_peaks(scenario, cfg, steps: int | None = None) -> dict[str, float]:
    """The largest magnitudes of the float model's run on ``scenario``'s observations
    (the first ``steps``; None: all) per quantity whose range the data set:
    ``covariance`` (the teacher KF/EKF's P and S over every step, as the ``kf`` variant
    computes them; missed frames grow P), ``inverse`` (det S and P H^T adj S),
    ``adjugate`` (adj S), ``psi`` and ``normaliser`` (the float Spike-Kal's
    sensitivities, its normaliser and summed gradient, with ``cfg``). A quantity the run
    took past the float range is left out."""
    from spikekal.models.filters.base import missing
    from spikekal.models.filters.kalman import make_kf
    from spikekal.models.filters.spikekal import SpikeKal

    peaks = {"covariance": 0.0, "inverse": 0.0, "adjugate": 0.0, "psi": 0.0,
             "normaliser": 0.0}
    H = np.asarray(scenario.H, dtype=float)
    m = H.shape[0]
    kf = make_kf(scenario)
    spike = SpikeKal(scenario.model, make_kf(scenario), cfg)
    adapter = spike.adapter
    with np.errstate(all="ignore"):
        for z in scenario.obs[:steps]:
            kf.predict()
            kf.update(z)
            spike.predict()
            spike.update(z)
            if not missing(z):
                S = kf.S
                adj = np.linalg.det(S) * np.linalg.inv(S) if m > 1 else np.ones((1, 1))
                _raise(peaks, "inverse", abs(np.linalg.det(S)),
                       np.max(np.abs(kf.P @ H.T @ adj)))
                _raise(peaks, "adjugate", np.max(np.abs(adj)))
                _raise(peaks, "covariance", np.max(np.abs(S)))
            _raise(peaks, "covariance", np.max(np.abs(kf.P)))
            if adapter is not None:
                _raise(peaks, "psi", np.max(np.abs(adapter.psi), initial=0.0),
                       np.max(np.abs(adapter.posterior_psi), initial=0.0))
                _raise(peaks, "normaliser", np.max(np.abs(adapter.norm), initial=0.0),
                       np.max(np.abs(adapter.grad), initial=0.0))
    return {q: v for q, v in peaks.items() if math.isfinite(v)}


def _raise(peaks: dict, quantity: str, *values) -> None:
    """peaks[quantity] = the largest of it and ``values`` (inf once any is not finite)."""
    for v in values:
        v = float(v)
        peaks[quantity] = max(peaks[quantity], v) if math.isfinite(v) else math.inf


def fit(scenario, cfg, steps: int | None = None):
    """``cfg`` (for a run of the first ``steps`` observations) with the formats of the
    data-driven quantities (``run_peaks``) lowered where their word would not hold
    MARGIN x the float run's peak; never raised, so a run the a-priori estimates
    (``derive``) already cover keeps its words. With two observations, det S that
    outgrows its format is held at a run-time scale instead (``scale_det_s``): its peak
    comes after the longest gap, and a format lowered to it leaves the det S of a step
    after a fix a few units or none."""
    peaks = run_peaks(scenario, cfg, steps)
    lowered: dict = {}
    two = scenario.m == 2
    for field, quantity, floor in (("q_p", "covariance", 0), ("q_s", "inverse", INVERSE_FLOOR),
                                   ("q_a", "adjugate", INVERSE_FLOOR), ("q_psi", "psi", 0),
                                   ("q_n", "normaliser", 0)):
        if quantity in peaks:
            q = min(getattr(cfg, field), fraction_bits(peaks[quantity], floor=floor))
            if q == getattr(cfg, field):
                continue
            if field == "q_s" and two:
                lowered["scale_det_s"] = True
            else:
                lowered[field] = q
    return dataclasses.replace(cfg, **lowered) if lowered else cfg
