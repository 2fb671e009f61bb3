"""Regenerate the real-track test set (tracks/*.csv) from the recorded flights that the
``traffic`` package ships as samples (OpenSky Network data: tracks/README.md).

Run from the repository root, in a virtual environment of its own (``traffic`` is a data
source here, not a dependency of spikekal; it needs pandas 2):

    python3 -m venv /tmp/traffic && /tmp/traffic/bin/pip install traffic 'pandas<3'
    /tmp/traffic/bin/python tracks/build.py

Per track: the recorded positions (latitude, longitude) of a stretch of the flight, with
the recording's stale positions (a state vector repeating the last fix: no new position)
and its glitches dropped (a fix farther from the line between its neighbours than both
MAX_ACCELERATION over the two intervals and JITTER_FACTOR times the recording's median
such distance, its own position jitter, allow); converted to east/north metres on the
tangent plane at the first fix (spikekal.models.tracking.geodesy); that is the truth. The
observations add Gaussian noise of sigma per axis, drawn from numpy's default_rng(seed):
sigma is the track's nominal
noise or JITTER_MARGIN times the recording's own position jitter, whichever is larger
(the jitter is the white part of the recorded positions, by the tool's own estimator:
no filter can tell it from the added noise, so it sets a floor under every filter's
error against this truth; docs/real-tracks.md). Dropped samples leave
gaps in the t column: the filters see them as missed frames. The same inputs give the
same files, byte for byte.
"""
from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "sw"))       # spikekal.models.tracking.geodesy, numpy only

from spikekal.models.tracking.geodesy import east_north  # noqa: E402  (after the path is set)
from spikekal.models.tracking.noise import fit_model  # noqa: E402

MAX_ACCELERATION = 30.0     # m/s^2 (3 g): no aircraft of these samples turns harder
JITTER_FACTOR = 6.0         # a glitch stands this far beyond the recording's typical jitter
JITTER_MARGIN = 3.0         # the added noise is at least this many times the recording's jitter


@dataclass(frozen=True)
class Track:
    name: str                # output file tracks/<name>.csv
    sample: str              # traffic.data.samples name
    sigma: float             # nominal added measurement noise, m per axis
    seed: int
    start: float = 0.0       # stretch of the recording, s from its first sample
    stop: float = np.inf
    held_out: bool = False   # not looked at while the front end was designed


TRACKS = (
    Track("kiruna", "kiruna", 50.0, 1),
    Track("vienna", "vienna", 50.0, 2),
    Track("samu31", "samu31", 15.0, 3),
    Track("rega_zh", "rega_zh", 15.0, 4),
    Track("belevingsvlucht", "belevingsvlucht", 20.0, 5, start=3000.0, stop=4800.0),
    Track("toulouse", "toulouse", 50.0, 11, held_out=True),
    Track("munich", "munich", 50.0, 12, held_out=True),
    Track("nice", "nice", 50.0, 13, held_out=True),
    Track("rega_sg", "rega_sg", 15.0, 14, held_out=True),
    Track("belevingsvlucht_late", "belevingsvlucht", 20.0, 15, start=12000.0, stop=13800.0,
          held_out=True),
    Track("cardiff", "cardiff", 50.0, 16, held_out=True),
    Track("franconia", "franconia", 30.0, 17, start=0.0, stop=3600.0, held_out=True),
)


def recording(sample: str):
    """(t in s from the first sample, latitude, longitude) of a traffic sample."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from traffic.data import samples
        data = getattr(samples, sample).data
    t = (data.timestamp - data.timestamp.iloc[0]).dt.total_seconds().to_numpy(dtype=float)
    return t, data.latitude.to_numpy(dtype=float), data.longitude.to_numpy(dtype=float)


def fresh_fixes(lat, lon) -> np.ndarray:
    """Rows that carry a new position (not a repetition of the previous row's)."""
    keep = np.ones(len(lat), dtype=bool)
    keep[1:] = (np.diff(lat) != 0) | (np.diff(lon) != 0)
    return keep & np.isfinite(lat) & np.isfinite(lon)


def off_line(t, east, north) -> tuple[np.ndarray, np.ndarray]:
    """Per inner fix: its distance from the line between its neighbours (at its time), and
    the acceleration's share of the two intervals that distance needs (0.5 h1 h2)."""
    h1, h2 = t[1:-1] - t[:-2], t[2:] - t[1:-1]
    w = h1 / (h1 + h2)
    de = east[1:-1] - ((1 - w) * east[:-2] + w * east[2:])
    dn = north[1:-1] - ((1 - w) * north[:-2] + w * north[2:])
    return np.hypot(de, dn), 0.5 * h1 * h2


def glitches(t, east, north) -> np.ndarray:
    """Indices of the glitches (removed one at a time, worst first)."""
    jitter = JITTER_FACTOR * float(np.median(off_line(t, east, north)[0]))
    index = np.arange(len(t))
    dropped = []
    while len(index) >= 3:
        distance, span = off_line(t[index], east[index], north[index])
        excess = distance / np.maximum(MAX_ACCELERATION * span, jitter)
        worst = int(np.argmax(excess))
        if excess[worst] <= 1.0:
            break
        dropped.append(int(index[worst + 1]))
        index = np.delete(index, worst + 1)
    return np.array(sorted(dropped), dtype=int)


def recording_jitter(t, east, north) -> float:
    """The larger axis's white position noise of the recording itself: the observation
    std of the constant-velocity model fitted to it by maximum likelihood."""
    from spikekal.models.tracking.timegrid import on_grid, time_grid

    grid = time_grid("recording", t, len(t))
    axes, _ = fit_model(on_grid(grid, np.column_stack([east, north])), grid.dt, "cv")
    return max(a.r for a in axes)


def build(track: Track) -> tuple[str, dict]:
    """The CSV text of a track and a summary of what was dropped."""
    t, lat, lon = recording(track.sample)
    inside = (t >= track.start) & (t <= track.stop)
    t, lat, lon = t[inside], lat[inside], lon[inside]
    fresh = fresh_fixes(lat, lon)
    t, lat, lon = t[fresh], lat[fresh], lon[fresh]
    bad = glitches(t, *east_north(lat, lon, (lat[0], lon[0])))
    keep = np.setdiff1d(np.arange(len(t)), bad)
    # time and position from the first fix that is kept (a stale or glitched first row
    # of the stretch is not the track's start)
    t, lat, lon = t[keep] - t[keep][0], lat[keep], lon[keep]
    east, north = east_north(lat, lon, (lat[0], lon[0]))
    jitter = recording_jitter(t, east, north)
    sigma = max(track.sigma, 5.0 * math.ceil(JITTER_MARGIN * jitter / 5.0))
    rng = np.random.default_rng(track.seed)
    noise = rng.standard_normal((len(t), 2)) * sigma
    lines = ["t,E,N,true_E,true_N"]
    lines += [f"{ti:.1f},{e + ne:.3f},{n + nn:.3f},{e:.3f},{n:.3f}"
              for ti, e, n, (ne, nn) in zip(t, east, north, noise, strict=True)]
    summary = {"rows": len(t), "stale": int((~fresh).sum()), "glitches": len(bad),
               "duration": float(t[-1]), "dt": float(np.median(np.diff(t))),
               "jitter": round(jitter, 1), "sigma": sigma}
    return "\n".join(lines) + "\n", summary


def main() -> None:
    for track in TRACKS:
        text, summary = build(track)
        (HERE / f"{track.name}.csv").write_text(text)
        print(f"{track.name}: {summary}")


if __name__ == "__main__":
    main()
