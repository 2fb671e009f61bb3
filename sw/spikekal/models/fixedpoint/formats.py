"""Fixed-point formats: the fraction bits of every quantity of the integer Spike-Kal.

Each quantity is a signed 32-bit word read as ``value = word / 2^q``. The formats
are fields of ``NetworkConfig`` (``q_*``); the ones whose range depends on the data
are derived before the run from what a compiler knows (the observations, P0, R, the
noise-free model run), each with a margin of 8 over that estimate; the others are
fixed by the NFU's field widths. ``fixed-point.md`` lists the measured ranges beside
these limits.
"""
from __future__ import annotations

import math

import numpy as np

MARGIN = 8.0          # headroom over a quantity's estimated peak
FRACTION_CAP = 24     # no quantity needs more fraction bits than the gains


def fraction_bits(peak: float, cap: int = FRACTION_CAP) -> int:
    """The most fraction bits that keep MARGIN x ``peak`` inside a signed 32-bit word (0
    for a peak past the word's range, infinite included: the program build then says
    which constant does not fit)."""
    peak = float(peak)
    if not MARGIN * peak < 2.0 ** 31:
        return 0
    peak = max(peak, 1e-9)
    return max(0, min(cap, 31 - math.ceil(math.log2(MARGIN * peak)) - 1))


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


def inverse_peak(scenario) -> float:
    """The largest entry expected of adj(S), det(S) and P H^T adj(S) (m >= 2): from the
    first step's S = H P1 H^T + R, P1 = J P0 J^T + Q, by Hadamard's bound det S <= s^m
    (s its largest diagonal entry) and |adj| <= s^(m-1)."""
    P0 = np.asarray(scenario.P0, dtype=float)
    H = np.asarray(scenario.H, dtype=float)
    m = H.shape[0]
    with np.errstate(all="ignore"):      # past the float range it is inf: 0 fraction bits
        J = np.asarray(scenario.model.jacobian(np.asarray(scenario.x0, dtype=float)),
                       dtype=float)
        P1 = J @ P0 @ J.T + np.asarray(scenario.Q, dtype=float)
        s = np.max(np.diag(H @ P1 @ H.T + np.asarray(scenario.R, dtype=float)))
        return float(max(s ** m, np.max(np.abs(P1 @ H.T)) * s ** (m - 1), s ** (m - 1)))


def derive(scenario) -> dict:
    """The data-dependent formats of a scenario's configuration."""
    q_x = fraction_bits(state_peak(scenario))
    cov = float(np.max(np.diag(scenario.P0)) + np.max(np.diag(scenario.R)))
    q_p = fraction_bits(cov)
    q_psi = max(0, q_x - 2)          # a sensitivity is about a state over a gain of 1/4 or more
    return {"q_x": q_x, "q_p": q_p, "q_psi": q_psi, "q_n": max(0, q_psi - 4),
            "q_s": fraction_bits(inverse_peak(scenario))}
