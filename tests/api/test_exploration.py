"""The co-design loop (``spikekal.api.exploration``): rows joined from their tasks, shared
tasks run once, failures recorded per row, outputs whole after every row, resume.

Default: in this process, the golden model and the references real, the machine's
cost (an ISS run of seconds per point) and the synthesis (minutes) replaced by
stand-ins; the NSGA-II search's rows against the grid's. Slow: the real measurements on
a local Dask cluster of two workers against the serial run, value for value, with a
worker killed on the way.
"""
import functools
import os

import numpy as np
import pandas as pd
import pytest

from spikekal.analysis.hardware import HardwareFigures
from spikekal.api import measure
from spikekal.api.exploration import explore, read_table
from spikekal.api.space import network_config, parse_space
from spikekal.errors import UserError
from spikekal.models.filters.base import run_filter
from spikekal.models.filters.kalman import make_kf, make_oracle
from spikekal.models.fixedpoint.golden import build_program, run_golden
from spikekal.models.scenarios import make

SMALL = """
scenarios = ["linear"]
seeds = [0, 1]
steps = 60
[knobs]
lanes = [1, 2]
ticks = [4, 8]
"""
ONE_SEED = SMALL.replace("seeds = [0, 1]", "seeds = [0]").replace("steps = 60", "steps = 30")
TIMING = ["accuracy_s", "cost_s", "hardware_s"]


def stand_in_hardware(nfu, settings):
    """Area growing with LANES and the weight width, no clock (module level: picklable)."""
    return HardwareFigures("core+nfu", settings.label, 5000 * nfu.lanes + 10 * nfu.w_bits,
                           1000, 7, 18.0, None, None, "not measured", "stand-in", 0.0)


def clocked_hardware(nfu, settings):
    """The stand-in with a clock that falls with LANES."""
    return HardwareFigures("core+nfu", settings.label, 5000 * nfu.lanes, 1000, 7, 18.0,
                           60.0 / nfu.lanes, 55.0 / nfu.lanes, "", "clocked stand-in", 0.0)


def killing_hardware(marker, nfu, settings):
    """The stand-in, but the first call kills its worker process (``marker`` records it)."""
    if not os.path.exists(marker):
        with open(marker, "w") as f:
            f.write(str(os.getpid()))
        os.kill(os.getpid(), 9)
    return stand_in_hardware(nfu, settings)


def stand_in_cost(job):
    knobs = dict(job.knobs)
    cycles = 1000.0 + 400.0 / knobs.get("lanes", 1) + 10 * knobs.get("ticks", 8)
    return {"cycles": cycles, "worst": cycles + 300, "instructions": 900.0, "network": 100.0,
            "adaptation": 600.0, "nj": cycles / 30, "nfu_nj": 1.0}


@pytest.fixture
def quick_cost(monkeypatch):
    monkeypatch.setitem(measure.TASKS, measure.CostJob, stand_in_cost)


def mse(x, scenario):
    idx = list(scenario.reported)
    return np.mean((x[:, idx] - scenario.truth[:, idx]) ** 2, axis=0)


def test_each_row_joins_its_tasks_and_shared_tasks_run_once(quick_cost, tmp_path):
    result = explore(parse_space(SMALL), out=tmp_path, workers=1, plots=False,
                     hardware=stand_in_hardware)
    table = result.table
    assert list(table["point"]) == ["lanes=1 ticks=4", "lanes=1 ticks=8", "lanes=2 ticks=4",
                                    "lanes=2 ticks=8"]
    assert (table["status"] == "ok").all() and result.measured == 4
    # 2 references and 4 golden runs (2 ticks x 2 seeds: LANES change no result), 4 costs,
    # 2 NFUs synthesised
    assert result.tasks == 2 + 4 + 4 + 2
    for ticks in (4, 8):
        expected, kf, oracle = [], [], []
        for seed in (0, 1):
            s = make("linear", seed, steps=60)
            run = run_golden(build_program(s, network_config(s, {"ticks": ticks})))
            expected.append(mse(run.x, s))
            kf.append(mse(run_filter(make_kf(s), s)[0], s))
            oracle.append(mse(run_filter(make_oracle(s), s)[0], s))
        for lanes in (1, 2):
            row = table[table["point"] == f"lanes={lanes} ticks={ticks}"].iloc[0]
            got = [row[f"mse_{state}"] for state in ("X", "Y", "Vx", "Vy")]
            np.testing.assert_allclose(got, np.mean(expected, axis=0), rtol=1e-12)
            ratio = np.mean(np.mean(expected, axis=0) / np.mean(kf, axis=0))
            assert row["ratio_kf"] == pytest.approx(ratio, rel=1e-12)
            assert row["kf_mse_X"] == pytest.approx(np.mean(kf, axis=0)[0], rel=1e-12)
            assert row["oracle_mse_Vy"] == pytest.approx(np.mean(oracle, axis=0)[3], rel=1e-12)
            assert row["luts"] == 5000 * lanes + 160 and row["neurons"] == 5
            assert row["cycles"] == 1000 + 400 / lanes + 10 * ticks
    # the front: LANES 2 buys cycles with LUTs, ticks 4 is cheaper at about the same error
    assert table["pareto"].any()
    written = read_table(tmp_path / "points.parquet")
    pd.testing.assert_frame_equal(written, table)
    assert written.attrs["code_version"] == measure.code_version()
    assert written.attrs["space"] == SMALL and written.attrs["complete"] is True
    csv = pd.read_csv(tmp_path / "points.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == 4
    assert (tmp_path / "space.toml").read_text() == SMALL


def test_with_a_clock_a_step_is_in_microseconds_and_the_front_uses_them(quick_cost):
    result = explore(parse_space(ONE_SEED), workers=1, plots=False, hardware=clocked_hardware)
    table = result.table
    for _, row in table.iterrows():
        lanes = row["lanes"]
        assert row["fmax_mhz"] == 60.0 / lanes and row["fmax_low_mhz"] == 55.0 / lanes
        assert row["us_per_step"] == pytest.approx(row["cycles"] / (60.0 / lanes), rel=1e-12)
        assert row["hardware"] == "pnr ecp5-25k x1" and "clocked stand-in" in \
            row["hardware_note"]
    assert result.objectives["linear"] == ("ratio_kf", "us_per_step", "luts", "nj")
    # LANES 1 at 4 ticks has the fastest step (LANES 2 saves cycles, halves the clock)
    front = table[table["pareto"]]
    assert "lanes=1 ticks=4" in set(front["point"])


def test_a_failing_point_is_recorded_with_its_reason_and_stops_no_other(quick_cost):
    space = parse_space(ONE_SEED.replace("ticks = [4, 8]", "q_p = [16, 27]")
                        .replace("lanes = [1, 2]", "lanes = [1]"))
    table = explore(space, workers=1, plots=False, hardware=stand_in_hardware).table
    by_point = {row["point"]: row for _, row in table.iterrows()}
    assert by_point["lanes=1 q_p=16"]["status"] == "ok"
    # with 4 integer bits (q_p = 27) a covariance saturates: a failed run, measured
    saturated = by_point["lanes=1 q_p=27"]
    assert saturated["status"] == "failed" and saturated["cycles"] > 0
    assert "accuracy" not in saturated["error"] and "saturation: seed 0: covariance" in \
        saturated["error"]
    assert not table[table["status"] != "ok"]["pareto"].any()


def unroutable_hardware(nfu, settings):
    """The stand-in, except that LANES 2 does not route."""
    if nfu.lanes == 2:
        raise UserError("the machine does not fit ecp5-25k: no seed routed")
    return stand_in_hardware(nfu, settings)


def test_cell_counts_stay_whole_numbers_in_the_csv_beside_a_failed_row(quick_cost, tmp_path):
    space = parse_space(ONE_SEED.replace("ticks = [4, 8]", "ticks = [4]"))
    table = explore(space, out=tmp_path, workers=1, plots=False,
                    hardware=unroutable_hardware).table
    assert list(table["status"]) == ["ok", "failed"]
    assert "no seed routed" in table["error"].iloc[1]
    header, ok, failed = (tmp_path / "points.csv").read_text().splitlines()[:3]
    luts = header.split(",").index("luts")
    assert ok.split(",")[luts] == "5160" and failed.split(",")[luts] == ""


def test_a_point_that_does_not_build_fails_alone(quick_cost):
    space = parse_space(ONE_SEED.replace("ticks = [4, 8]", "q_v = [14, 24]")
                        .replace("lanes = [1, 2]", "lanes = [1]"))
    table = explore(space, workers=1, plots=False, hardware=stand_in_hardware).table
    assert list(table["status"]) == ["ok", "failed"]
    assert "accuracy: this scenario does not fit the fixed-point formats: the NFU's register " \
           "V_TH = 16777216 does not fit" in table["error"].iloc[1]
    assert table["error"].iloc[0] == "" and np.isnan(table["mse_X"].iloc[1])


def test_resume_keeps_the_rows_of_this_code_version(quick_cost, tmp_path, monkeypatch):
    space = parse_space(ONE_SEED)
    explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware)
    with pytest.raises(UserError, match=r"holds a table .* --resume"):
        explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware)
    again = explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware,
                    resume=True)
    assert (again.measured, again.resumed, again.tasks, len(again.table)) == (0, 4, 0, 4)
    monkeypatch.setattr(measure, "code_version", lambda: "other")
    changed = explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware,
                      resume=True)
    assert (changed.measured, changed.dropped) == (4, 4)
    assert set(read_table(tmp_path / "points.parquet")["code_version"]) == {"other"}


def test_an_interrupted_sweep_keeps_every_finished_row(monkeypatch, tmp_path):
    calls = []

    def interrupted_cost(job):
        calls.append(job)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return stand_in_cost(job)

    monkeypatch.setitem(measure.TASKS, measure.CostJob, interrupted_cost)
    space = parse_space(ONE_SEED)
    with pytest.raises(KeyboardInterrupt):
        explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware)
    kept = read_table(tmp_path / "points.parquet")
    assert len(kept) == 2 and kept.attrs["complete"] is False
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".spikekal-")]
    resumed = explore(space, out=tmp_path, workers=1, plots=False, hardware=stand_in_hardware,
                      resume=True)
    assert (resumed.resumed, resumed.measured) == (2, 2)


def test_progress_counts_points_done_and_failed(quick_cost):
    seen = []
    space = parse_space(ONE_SEED.replace("ticks = [4, 8]", "q_v = [14, 24]"))
    explore(space, workers=1, plots=False, hardware=stand_in_hardware, progress=seen.append)
    assert [(p.done, p.total) for p in seen] == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert [p.failed for p in seen] == [0, 1, 1, 2]
    assert seen[-1].left == 0 and all(p.left is not None for p in seen)


def _same_values(a, b):
    pd.testing.assert_frame_equal(a.drop(columns=TIMING).reset_index(drop=True),
                                  b.drop(columns=TIMING).reset_index(drop=True))


@pytest.mark.slow
def test_a_local_cluster_of_two_workers_gives_the_serial_table(tmp_path):
    # the real measurements (the cost on the ISS too); the synthesis a stand-in that kills
    # the first worker to run it
    space = parse_space(ONE_SEED.replace("ticks = [4, 8]", "ticks = [4]"))
    serial = explore(space, workers=1, plots=False, hardware=stand_in_hardware)
    marker = str(tmp_path / "killed")
    parallel = explore(space, workers=2, plots=False,
                       hardware=functools.partial(killing_hardware, marker))
    assert os.path.exists(marker)                           # a worker died on the way
    assert parallel.workers == 2 and parallel.address.startswith("tcp://")
    assert (parallel.table["status"] == "ok").all() and len(parallel.table) == 2
    _same_values(serial.table, parallel.table)


@pytest.mark.parametrize("method", ["nsga2", "tpe"])
def test_the_searchs_rows_are_the_grids_and_the_same_on_every_run(quick_cost, method):
    search = f'[search]\nmethod = "{method}"\ntrials = 3\npopulation = 2\n'
    grid = explore(parse_space(ONE_SEED), workers=1, plots=False,
                   hardware=stand_in_hardware).table
    found = explore(parse_space(ONE_SEED + search), workers=1, plots=False,
                    hardware=stand_in_hardware)
    again = explore(parse_space(ONE_SEED + search), workers=1, plots=False,
                    hardware=stand_in_hardware)
    assert list(found.table["point"]) == list(again.table["point"])     # seeded
    assert found.measured == 3 and set(found.table["origin"]) == {method}
    assert sorted(found.table["trial"])[0] == 0
    for _, row in found.table.iterrows():
        twin = grid[grid["point"] == row["point"]]
        _same_values(twin.drop(columns=["origin", "trial", "pareto"]),
                     pd.DataFrame([row]).drop(columns=["origin", "trial", "pareto"]))


def test_a_search_is_compared_with_the_grids_front():
    from spikekal.api.search import compare_fronts

    def table(points):
        return pd.DataFrame([{"scenario": "linear", "status": "ok", "point": name,
                              "ratio_kf": a, "cycles": c, "nj": 1.0}
                             for name, (a, c) in points.items()])

    grid = table({"A": (0.5, 100), "B": (1.0, 50), "C": (1.0, 100), "D": (0.8, 120)})
    found = table({"A": (0.5, 100), "C": (1.0, 100)})
    c = compare_fronts(found, grid)["linear"]
    assert (c.evaluations, c.grid_points, c.grid_front, c.found) == (2, 4, 2, 1)
    assert c.coverage == 0.5 and c.objectives == ("ratio_kf", "cycles", "nj")
    # normalised to the grid's range, reference 1.1: A = (0, 5/7) and B = (1, 0) dominate
    # 1.1 (1.1 - 5/7) + 0.1 (5/7); the search's front is A alone (nj is constant)
    a = 1.1 * (1.1 - 5 / 7)
    assert c.hypervolume == pytest.approx(a / (a + 0.1 * 5 / 7), abs=0.01)
