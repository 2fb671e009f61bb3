"""tracks/build.py without the traffic package: a recording made here, so the rules for a
stretch's rows are checked by hand."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

# tracks/build.py by its path: "build" is also a PyPI package's name
_SPEC = importlib.util.spec_from_file_location(
    "tracks_build", Path(__file__).resolve().parents[2] / "tracks" / "build.py")
assert _SPEC is not None and _SPEC.loader is not None
build = sys.modules["tracks_build"] = importlib.util.module_from_spec(_SPEC)  # dataclasses
_SPEC.loader.exec_module(build)


def test_a_stretch_that_starts_without_a_fix_starts_at_its_first_fix(monkeypatch):
    """The README's t is seconds from the first fix and E, N metres from it: a stretch
    whose first rows carry no position (NaN) or repeat one begins at its first fresh
    fix, t = 0 and the truth at the origin."""
    t = np.arange(600.0)
    lat = 47.0 + 1e-4 * t                    # about 11 m a second northwards
    lon = np.full_like(t, 8.0)
    lat[100:110] = np.nan                    # the stretch (from t = 100) starts without fixes
    lat[111:113] = lat[110]                  # then repeats its first fix twice
    monkeypatch.setattr(build, "recording", lambda sample: (t, lat, lon))
    text, summary = build.build(build.Track("x", "x", 20.0, 1, start=100.0, stop=400.0))
    rows = [line.split(",") for line in text.splitlines()[1:]]
    assert rows[0][0] == "0.0" and rows[0][3:] == ["0.000", "0.000"]
    assert rows[1][0] == "3.0"                # rows 111 and 112 repeated row 110's fix
    assert summary["rows"] == len(rows) == len(range(110, 401)) - 2
    assert abs(float(rows[-1][4]) - 1e-4 * (400 - 110) * 111_200) < 200   # metres north
