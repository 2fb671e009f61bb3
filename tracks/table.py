"""Print the real-track tables of docs/real-tracks.md: every method of ``spikekal filter``
(its defaults: model and noise from the data) on every track of tracks/, each axis's MSE
beside the raw measurements'. Run from the repository root (``PYTHONPATH=sw:hw:firmware``
without an installed spikekal): ``python tracks/table.py``."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from build import TRACKS  # noqa: E402  (tracks/build.py, after the path is set)

from spikekal.api import filter_observations  # noqa: E402
from spikekal.api.filtering import MEASUREMENTS  # noqa: E402


def row(path: Path) -> tuple[list[str], str]:
    """One track's methods and its row: dt and steps, model, q and r per axis, the raw
    measurements' MSE, every method's (and the worse axis's difference from raw, in %)."""
    result = filter_observations(path)
    track = result.track
    assert track is not None
    m = result.scenario.m
    mse = {name: values[:m] for name, values in result.mse().items()}
    raw = mse.pop(MEASUREMENTS)
    cells = []
    for values in mse.values():
        ratio = values / raw
        share = f" ({100 * (ratio.max() - 1):+.0f} %)" if np.isfinite(ratio).all() else ""
        cells.append(_cell(values) + share)
    q = " / ".join(f"{v:.3g}" for v in track.q)
    r = " / ".join(f"{v:.3g}" for v in track.r)
    return list(mse), (f"| {path.stem} | {track.grid.dt:g} s, {result.scenario.T} | "
                       f"{track.model}, {q}, {r} | {_cell(raw)} | " + " | ".join(cells) + " |")


def _cell(values) -> str:
    return " / ".join(f"{v:,.0f}" if np.isfinite(v) else "diverged" for v in values)


def main() -> None:
    for held_out in (False, True):
        rows = [row(HERE / f"{t.name}.csv") for t in TRACKS if t.held_out == held_out]
        methods = rows[0][0]
        print("| track | dt, steps | model, q, r | raw (sigma^2) | " + " | ".join(methods)
              + " |")
        print("|---" * (4 + len(methods)) + "|")
        print("\n".join(line for _, line in rows))
        print()


if __name__ == "__main__":
    main()
