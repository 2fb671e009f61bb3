"""A track's stamps as steps of one time grid."""
from __future__ import annotations

import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.models.tracking.timegrid import grid_times, on_grid, time_grid


def test_time_grid_from_irregular_stamps():
    t = np.array([0.0, 2.0, 3.0, 7.0, 8.0, 10.0])
    grid = time_grid("g", t, len(t))
    assert grid.dt == 1.0 and list(grid.slots) == [0, 2, 3, 7, 8, 10] and grid.steps == 11
    assert list(grid_times(grid, t)) == list(np.arange(11.0))
    assert np.isnan(on_grid(grid, t[:, None])[1, 0])
    t = np.array([0.0, 1.5, 3.0, 3.5, 6.0])          # the shortest interval / 1 fits no grid
    grid = time_grid("g", t, len(t))
    assert grid.dt == 0.5 and list(grid.slots) == [0, 3, 6, 7, 12]


def test_stamps_off_every_grid_or_going_back_are_refused():
    with pytest.raises(UserError, match="fit no common time step"):
        time_grid("g", np.array([0.0, 1.0, 2.0 + np.pi / 100]), 3)
    with pytest.raises(UserError, match="must increase"):
        time_grid("g", np.array([0.0, 1.0, 1.0]), 3)
    with pytest.raises(UserError, match="resample it to a coarser grid"):
        time_grid("g", np.array([0.0, 1.0, 1000.0]), 3)
    with pytest.raises(UserError, match="--dt"):
        time_grid("g", None, 3)
