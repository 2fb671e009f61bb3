"""The targets of docs/real-tracks.md on the real-track test set (tracks/), with every
default of ``spikekal filter``: what holds is asserted; what does not (SNN Kalman above
the raw measurements, Spike-Kal above the best classical filter) is measured and said in
the page's "Against the targets"."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikekal.api import filter_observations
from spikekal.api.filtering import MEASUREMENTS

TRACKS = Path(__file__).resolve().parents[2] / "tracks"
TEST_SET = ("kiruna", "vienna", "samu31", "rega_zh", "belevingsvlucht")
HELD_OUT = ("toulouse", "munich", "nice", "rega_sg", "belevingsvlucht_late", "cardiff",
            "franconia")


@pytest.mark.slow
@pytest.mark.parametrize("name", TEST_SET)
def test_the_filters_beat_the_raw_measurements_on_a_recorded_track(name):
    result = filter_observations(TRACKS / f"{name}.csv")
    m = result.scenario.m
    mse = {method: values[:m] for method, values in result.mse().items()}
    raw = mse[MEASUREMENTS]
    for method in ("KF", "Adaptive KF", "IMM", "Spike-Kal", "Spike-Kal (one-multiply)"):
        assert np.all(mse[method] <= raw), (name, method, mse[method], raw)
    assert np.all(mse["Spike-Kal"] <= 0.95 * raw), (name, mse["Spike-Kal"], raw)
    # a method that diverged is NaN (printed "diverged"), never a number past the data
    for method, values in mse.items():
        assert np.all(np.isnan(values) | (values < 1e4 * raw)), (name, method, values)


def _golden_against_float(name):
    """(the golden run, its whole-run MSE over the float Spike-Kal's per reported state)."""
    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.spikekal import make_spikekal
    from spikekal.models.fixedpoint.golden import build_program, run_golden
    from spikekal.models.observations import read_track

    scenario = read_track(TRACKS / f"{name}.csv").scenario
    golden = run_golden(build_program(scenario))
    idx, truth = list(scenario.reported), scenario.truth
    known = ~np.isnan(truth[:, idx]).all(axis=1)

    def mse(x):
        return np.mean((x[known][:, idx] - truth[known][:, idx]) ** 2, axis=0)

    return golden, mse(golden.x) / mse(run_filter(make_spikekal(scenario), scenario)[0])


def test_the_formats_cover_a_track_whose_gaps_outgrow_the_first_prediction():
    """franconia (a glider's fixes every 4-8 s on a 1 s grid: 3,236 of 3,598 steps
    missed, gaps of up to 203 steps): across a gap P, S and the sensitivities grow far
    past the first prediction the a-priori formats look at; with those alone the golden
    model saturated (psi 12,209 times) and diverged. The formats fitted to the float
    run hold it."""
    golden, ratio = _golden_against_float("franconia")
    assert golden.saturations == {}, golden.saturations
    assert np.all(np.abs(ratio - 1) < 0.02), ratio.round(4)


@pytest.mark.slow
@pytest.mark.parametrize("name", TEST_SET + HELD_OUT)
def test_the_golden_fixed_point_follows_the_float_filter_on_a_recorded_track(name):
    """The machine's arithmetic on a track's scales (5 s steps, r ~130 m, kilometres from
    the first fix; a constant-acceleration model; long gaps): no saturation, the
    whole-run MSE within 2 % of the float Spike-Kal's (issue 22). Its formats once
    saturated det S at step 0 here and diverged."""
    golden, ratio = _golden_against_float(name)
    assert golden.saturations == {}, (name, golden.saturations)
    assert np.all(np.abs(ratio - 1) < 0.02), (name, ratio.round(4))
