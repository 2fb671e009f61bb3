"""Innovation gating: glitches in a track are found and left out as missed frames.

A Kalman filter with the track's model and noise runs over the observations; an
observation whose normalised innovation squared exceeds the chi-square quantile of
GATE_PROBABILITY (m degrees of freedom) is an outlier: reported with its time, and
not used (the filter coasts through it, and so do the filters downstream, which see
it as a missed frame). Only an observation right after an accepted one is gated: the
first after a gap or after an outlier is taken whatever its NIS (over a gap the track
may have turned, and a gate that stays shut would lose it; a glitch is one bad fix in a
run of good ones), and so are the first GATE_AFTER observations (the filter starts
diffuse: its first predictions are not yet a track to gate against). The same pass gives the
NIS of every kept step for the fit check.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spikekal.models.filters.kalman import KalmanFilter
from spikekal.models.tracking.consistency import chi2_quantile

GATE_PROBABILITY = 1 - 1e-5     # a consistent observation is gated once in 100,000 steps
GATE_AFTER = 10


@dataclass(frozen=True)
class Gated:
    """The observations with the outliers removed (NaN rows), the outliers' steps, and
    per step the NIS and each axis's normalised innovation (NaN where not observed)."""

    obs: np.ndarray
    outliers: tuple[int, ...]
    nis: np.ndarray
    normalised: np.ndarray
    threshold: float


def gate(scenario, obs: np.ndarray | None = None) -> Gated:
    """Run the scenario's KF (its model, Q, R, x0, P0) over ``obs`` (default: the
    scenario's), gating as above."""
    obs = np.asarray(scenario.obs if obs is None else obs, dtype=float)
    m = obs.shape[1]
    threshold = chi2_quantile(GATE_PROBABILITY, m)
    kf = KalmanFilter(scenario.model, scenario.Q, scenario.R, scenario.x0, scenario.P0)
    kept = obs.copy()
    nis = np.full(len(obs), np.nan)
    normalised = np.full(obs.shape, np.nan)
    outliers = []
    seen = 0
    after_accepted = False
    with np.errstate(all="ignore"):
        for t, z in enumerate(obs):
            kf.predict()
            if np.isnan(z).any():
                after_accepted = False
                continue
            nu = z - kf.H @ kf.x
            S = kf.H @ kf.P @ kf.H.T + kf.R
            value = float(nu @ np.linalg.solve(S, nu))
            if not np.isfinite(value):
                break
            seen += 1
            if value > threshold and after_accepted and seen > GATE_AFTER:
                outliers.append(t)
                kept[t] = np.nan
                after_accepted = False
                continue
            after_accepted = True
            nis[t] = value
            normalised[t] = nu / np.sqrt(np.diag(S))
            kf.update(z)
    return Gated(kept, tuple(outliers), nis, normalised, threshold)
