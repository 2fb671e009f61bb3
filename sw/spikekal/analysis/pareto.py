"""Pareto fronts: the design points no other point beats in every objective.

Every objective is minimised (an error ratio, cycles or microseconds, LUTs, nJ). Point
a dominates point b when a is no worse in every objective and better in one; the front
is the points nobody dominates (equal points are on it together). ``hypervolume``
measures a front against a reference point, so two searches' fronts can be compared
by one number (``coverage`` by how many of one front's points the other found).
"""
from __future__ import annotations

import numpy as np

ACCURACY = "ratio_kf"                  # the MSE over the KF/EKF's, mean over the states
TIMES = ("us_per_step", "cycles")      # microseconds when every row has a clock, else cycles
AREA = "luts"
ENERGY = "nj"


def pareto_mask(values) -> np.ndarray:
    """For an (n points x k objectives) array, True where the point is on the front."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"objective values must be points x objectives, got shape {v.shape}")
    if np.isnan(v).any():
        raise ValueError("objective values must all be measured (no NaN)")
    front = np.ones(len(v), dtype=bool)
    for i in range(len(v)):
        no_worse = np.all(v <= v[i], axis=1)
        better = np.any(v < v[i], axis=1)
        front[i] = not np.any(no_worse & better)
    return front


def normalise(values, low, high) -> np.ndarray:
    """Each objective mapped to [0, 1] over [low, high] (a constant objective to 0)."""
    v = np.asarray(values, dtype=float)
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    span = np.where(high > low, high - low, 1.0)
    return (v - low) / span


def hypervolume(front, reference, low=None, samples: int = 200_000, seed: int = 0) -> float:
    """The volume that ``front`` (points x objectives, minimised) dominates below
    ``reference``: exact in up to two objectives, else a seeded Monte Carlo estimate over
    the box from ``low`` (default: the front's minimum; give the same ``low`` to compare
    two fronts) to ``reference``, with a standard error under 0.25 % of the box at the
    default samples."""
    f = np.asarray(front, dtype=float)
    ref = np.asarray(reference, dtype=float)
    f = f[np.all(f < ref, axis=1)]
    if len(f) == 0:
        return 0.0
    if f.shape[1] == 1:
        return float(ref[0] - f[:, 0].min())
    if f.shape[1] == 2:
        f = f[np.argsort(f[:, 0], kind="stable")]
        volume, best = 0.0, ref[1]
        for x, y in f:
            if y < best:
                volume += (ref[0] - x) * (best - y)
                best = y
        return float(volume)
    low = f.min(axis=0) if low is None else np.minimum(np.asarray(low, dtype=float),
                                                        f.min(axis=0))
    rng = np.random.default_rng(seed)
    points = low + rng.random((samples, f.shape[1])) * (ref - low)
    dominated = np.zeros(samples, dtype=bool)
    for p in f:
        dominated |= np.all(points >= p, axis=1)
    return float(dominated.mean() * np.prod(ref - low))


def coverage(found, front) -> float:
    """The share of ``front``'s points (rows) that ``found`` holds too (exactly)."""
    found = {tuple(row) for row in np.asarray(found, dtype=float)}
    rows = [tuple(row) for row in np.asarray(front, dtype=float)]
    return sum(row in found for row in rows) / len(rows) if rows else 1.0


def objectives_of(rows) -> tuple[str, ...]:
    """The objectives of a scenario's front (``rows``: its successful rows, a DataFrame):
    accuracy, time (microseconds if every row has them, else cycles), area if every row
    has it, energy."""
    time = next((t for t in TIMES if t in rows and rows[t].notna().all()), TIMES[-1])
    chosen = [ACCURACY, time] + ([AREA] if AREA in rows and rows[AREA].notna().all() else [])
    return tuple(chosen + [ENERGY])


def mark_fronts(frame):
    """``frame`` (the table of ``spikekal explore``) with its ``pareto`` column set: True
    on each scenario's front among its successful rows; and the objectives per scenario."""
    frame = frame.copy()
    frame["pareto"] = False
    objectives = {}
    for scenario in dict.fromkeys(frame["scenario"]):
        ok = frame[(frame["scenario"] == scenario) & (frame["status"] == "ok")]
        if ok.empty:
            continue
        names = objectives_of(ok)
        objectives[scenario] = names
        mask = pareto_mask(ok[list(names)].to_numpy(dtype=float))
        frame.loc[ok.index[mask], "pareto"] = True
    frame["pareto"] = frame["pareto"].astype(bool)
    return frame, objectives
