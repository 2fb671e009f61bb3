"""A track's time stamps as steps of one time grid; the gaps between them are missed frames.

The filters and the machine step with one dt (the firmware folds F and Q into constants:
docs/real-tracks.md, "Irregular time stamps"). A recording whose stamps vary is put on the
finest grid its intervals share: the grid step is the shortest interval, or a whole
fraction of it (down to 1/MAX_DIVISOR), such that every stamp lies on the grid within
SNAP_TOLERANCE of a step; the rows are then the grid steps they fall on and every step
between two rows is a missed frame. For the constant-velocity and constant-acceleration
models that is exact: k steps of dt predict as one step of k dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spikekal.errors import UserError
from spikekal.numerals import LARGEST, SMALLEST, in_range

SNAP_TOLERANCE = 0.01    # a stamp may sit this fraction of a step off the grid
MAX_DIVISOR = 12         # the grid step is at least the shortest interval / MAX_DIVISOR
MAX_FILL = 50            # at most this many grid steps per row (else: resample the data)
MAX_STEPS = 2_000_000


@dataclass(frozen=True)
class TimeGrid:
    """Grid step ``dt`` and, per input row, the grid step it falls on (0 for the first)."""

    dt: float
    slots: np.ndarray
    offset: float          # largest distance of a stamp from its grid instant, in s

    @property
    def steps(self) -> int:
        return int(self.slots[-1]) + 1

    @property
    def regular(self) -> bool:
        """True when every row is the next step (no gap)."""
        return self.steps == len(self.slots)


def time_grid(path, t: np.ndarray | None, rows: int, dt: float | None = None) -> TimeGrid:
    """The grid of a track: every row the next step of ``dt`` when it is given (it
    overrides the time column, as ``--dt`` does), else from the stamps."""
    if dt is not None:
        if not (math.isfinite(dt) and dt > 0):
            raise UserError(f"--dt must be a finite time step > 0, got {dt}")
        return TimeGrid(dt, np.arange(rows), 0.0)
    if t is None:
        raise UserError(f"{path}: no column 't'; give the time step with --dt")
    with np.errstate(all="ignore"):        # stamps 1e308 apart: an infinite step, refused
        steps = np.diff(t)
    if not np.all(steps > 0):
        row = int(np.flatnonzero(~(steps > 0))[0]) + 1
        raise UserError(f"{path}: column 't' must increase from row to row (data row "
                        f"{row + 1} is at {t[row]:g}, after {t[row - 1]:g})")
    span = float(t[-1] - t[0])
    for step in (float(steps.min()) / k for k in range(1, MAX_DIVISOR + 1)):
        units = (t - t[0]) / step
        slots = np.rint(units)
        offset = float(np.max(np.abs(units - slots)))
        if offset <= SNAP_TOLERANCE:
            if not in_range(step):
                raise UserError(f"{path}: column 't' steps by {step:.3g}; the time step must "
                                f"be between {SMALLEST:g} and {LARGEST:g} (rescale the column, "
                                "e.g. to other units, or give --dt)")
            grid = TimeGrid(step, slots.astype(np.int64), offset * step)
            _check_size(path, grid, rows)
            return grid
    raise UserError(f"{path}: the time stamps fit no common time step (the shortest interval "
                    f"{steps.min():g} s over {span:g} s, tried down to 1/{MAX_DIVISOR} of it); "
                    "resample the track to a regular grid")


def _check_size(path, grid: TimeGrid, rows: int) -> None:
    if grid.steps > MAX_STEPS or grid.steps > MAX_FILL * rows:
        raise UserError(f"{path}: on the common time step {grid.dt:g} s the track is "
                        f"{grid.steps} steps for {rows} rows; resample it to a coarser grid "
                        "or give --dt")


def on_grid(grid: TimeGrid, values: np.ndarray) -> np.ndarray:
    """Rows of ``values`` placed at their grid steps; NaN at the steps between them."""
    out = np.full((grid.steps,) + values.shape[1:], np.nan)
    out[grid.slots] = values
    return out


def grid_times(grid: TimeGrid, t: np.ndarray | None) -> np.ndarray | None:
    """The time of every grid step: a row's own stamp, the grid instant between rows
    (None without a time column)."""
    if t is None:
        return None
    times = t[0] + grid.dt * np.arange(grid.steps)
    times[grid.slots] = t
    return times
