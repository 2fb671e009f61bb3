"""Latitude and longitude to local metres."""
from __future__ import annotations

import pytest

from spikekal.models.tracking.geodesy import east_north


def test_east_north_against_hand_worked_distances():
    # one minute of latitude is 1852 m (the nautical mile) near 45 degrees; a degree of
    # longitude on the equator is 111,319.5 m on WGS 84
    e, n = east_north([45 + 1 / 60], [7.0], (45.0, 7.0))
    assert abs(e[0]) < 0.5 and n[0] == pytest.approx(1852.0, rel=2e-3)
    e, n = east_north([0.0], [1.0], (0.0, 0.0))
    assert e[0] == pytest.approx(111_319.5, rel=1e-4) and abs(n[0]) < 1.0
