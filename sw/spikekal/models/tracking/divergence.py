"""When a filter has diverged: its estimate is not finite, or has left the region the
observations span by more than SPAN_FACTOR times that span (with a floor of FLOOR_SIGMAS
observation stds, for data that hardly move). Past that point its figures say nothing
about the track: the tables print "diverged", never the number."""
from __future__ import annotations

import numpy as np

SPAN_FACTOR = 10.0
FLOOR_SIGMAS = 100.0


def diverged_at(estimates: np.ndarray, obs: np.ndarray, H: np.ndarray, R: np.ndarray):
    """The first step at which ``estimates`` (T x n) have diverged, or None."""
    with np.errstate(all="ignore"):
        seen = obs[~np.isnan(obs).any(axis=1)]
        lo, hi = seen.min(axis=0), seen.max(axis=0)
        reach = SPAN_FACTOR * (hi - lo) + FLOOR_SIGMAS * np.sqrt(np.diag(R))
        positions = estimates @ np.asarray(H, dtype=float).T
        bad = ~np.isfinite(estimates).all(axis=1)
        bad |= ((positions < lo - reach) | (positions > hi + reach)).any(axis=1)
    return int(np.flatnonzero(bad)[0]) if bad.any() else None
