"""Pareto fronts by hand: dominance, ties, hypervolumes with closed forms, the table's
fronts per scenario over its successful rows."""
import numpy as np
import pandas as pd
import pytest

from spikekal.analysis.pareto import (coverage, hypervolume, mark_fronts, objectives_of,
                                      pareto_mask)


def test_the_front_is_the_points_nobody_beats_in_every_objective():
    points = [[1, 5], [2, 2], [5, 1], [3, 3], [2, 2], [1, 6], [6, 6]]
    # (3, 3) and (6, 6) lose to (2, 2); (1, 6) to (1, 5); the two (2, 2) tie, both stay
    assert pareto_mask(points).tolist() == [True, True, True, False, True, False, False]


def test_one_objective_keeps_only_the_best():
    assert pareto_mask([[3], [1], [2], [1]]).tolist() == [False, True, False, True]


def test_unmeasured_objectives_are_refused():
    with pytest.raises(ValueError, match="NaN"):
        pareto_mask([[1, np.nan]])


def test_two_dimensional_hypervolume_is_the_staircase_area():
    # below (4, 4): [1,4]x[3,4] + [2,4]x[1,3] = 3 + 4
    assert hypervolume([[1, 3], [2, 1], [3, 3.5]], [4, 4]) == 7.0
    assert hypervolume([[5, 5]], [4, 4]) == 0.0


def test_monte_carlo_hypervolume_of_a_box_in_three_dimensions():
    # one point at (0.5, 0.5, 0.5) under the unit reference: an eighth of the cube
    volume = hypervolume([[0.5, 0.5, 0.5]], [1, 1, 1], low=[0, 0, 0])
    assert volume == pytest.approx(0.125, abs=0.003)
    # two overlapping boxes: 0.5^3 + 0.75 * 0.25 * 0.5, less their intersection
    # [0.5, 1] x [0.75, 1] x [0.5, 1]
    both = hypervolume([[0.5, 0.5, 0.5], [0.25, 0.75, 0.5]], [1, 1, 1], low=[0, 0, 0])
    assert both == pytest.approx(0.125 + 0.09375 - 0.0625, abs=0.003)


def test_coverage_counts_the_front_points_found():
    assert coverage([[1, 2], [9, 9]], [[1, 2], [2, 1]]) == 0.5
    assert coverage([], [[1, 2]]) == 0.0


def _rows(scenario, values, status="ok"):
    return [{"scenario": scenario, "status": status, "ratio_kf": a, "cycles": c,
             "us_per_step": None, "luts": lut, "nj": e} for a, c, lut, e in values]


def test_each_scenario_has_its_own_front_over_its_successful_rows():
    frame = pd.DataFrame(
        _rows("linear", [(1.0, 100, 10, 5), (0.9, 200, 10, 5), (1.1, 150, 20, 6)])
        + _rows("linear", [(0.1, 1, 1, 1)], status="failed")      # would beat them all
        + _rows("uav", [(2.0, 500, 30, 9)]))
    marked, objectives = mark_fronts(frame)
    assert marked["pareto"].tolist() == [True, True, False, False, True]
    assert objectives == {"linear": ("ratio_kf", "cycles", "luts", "nj"),
                          "uav": ("ratio_kf", "cycles", "luts", "nj")}


def test_microseconds_are_the_time_objective_when_every_row_has_a_clock():
    frame = pd.DataFrame(_rows("linear", [(1.0, 100, 10, 5), (0.9, 200, 10, 5)]))
    assert objectives_of(frame)[1] == "cycles"
    frame["us_per_step"] = [2.0, 3.0]
    frame["luts"] = [None, 10]
    assert objectives_of(frame) == ("ratio_kf", "us_per_step", "nj")
