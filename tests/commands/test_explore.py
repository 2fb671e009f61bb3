"""``spikekal explore``: its output and files on a small space (the machine's cost a
stand-in, as in tests/api/test_exploration.py), and every bad input as one line and exit 2."""
import pytest

from spikekal.api import measure
from spikekal.commands.cli import main

SPACE = """
scenarios = ["linear", "uav"]
seeds = 1
steps = 30
[knobs]
lanes = [1, 2]
[hardware]
measure = "none"
"""


def cli(capsys, *argv):
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def stand_in_cost(job):
    cycles = 1000.0 + 100.0 / dict(job.knobs)["lanes"]
    return {"cycles": cycles, "worst": cycles, "instructions": 900.0, "network": 100.0,
            "adaptation": 600.0, "nj": 30.0 + dict(job.knobs)["lanes"], "nfu_nj": 1.0}


def test_explore_prints_the_fronts_and_writes_the_table_and_figures(tmp_path, capsys,
                                                                    monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.setitem(measure.TASKS, measure.CostJob, stand_in_cost)
    space = tmp_path / "small.toml"
    space.write_text(SPACE)
    out = tmp_path / "out"
    status, text, err = cli(capsys, "explore", space, "--out", out, "--workers", "1")
    assert status == 0, err
    assert text.startswith("explore: a grid of 2 points x 2 scenarios, 1 seeds")
    # LANES 2 costs fewer cycles, LANES 1 less energy: both on each front
    for scenario in ("linear", "uav"):
        assert f"{scenario}: 2 points on the front of ratio_kf, cycles, nj" in text
    assert "4 rows: 4 measured now, 0 resumed, 0 failed" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "front-linear.png", "front-uav.png", "points.csv", "points.parquet", "space.toml"]
    assert "explore: [" in err and "4/4 points, 0 failed" in err
    status, text, err = cli(capsys, "explore", space, "--out", out, "--workers", "1",
                            "--resume", "--no-plot")
    assert status == 0 and "0 measured now, 4 resumed" in text


@pytest.mark.parametrize("content, argv, words", [
    ("[knobs]\nticks = [3]", [], ["knobs.ticks = 3", "power of two"]),
    ("seeds = [", [], ["not a TOML file"]),
    ('[hardware]\nmeasure = "fmax"', [], ["hardware.measure = 'fmax'", "none, synth, pnr"]),
    ("", ["--workers", "0"], ["--workers must be at least 1"]),
    ("", ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], ["--workers is for a local"]),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, argv, words):
    space = tmp_path / "bad.toml"
    space.write_text(content + ('\n[hardware]\nmeasure = "none"\n' if "[" not in content[:1]
                                else ""))
    status, _, err = cli(capsys, "explore", space, "--out", tmp_path / "o", "--no-plot", *argv)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith("spikekal explore: error: ")
    for word in words:
        assert word in lines[0], lines[0]


def test_without_the_table_libraries_it_says_how_to_get_them(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "pyarrow" else real(name, *a))
    status, _, err = cli(capsys, "explore", tmp_path / "any.toml")
    assert status == 2 and "explore needs pyarrow: pip install 'spikekal[explore]'" in err


def test_a_missing_space_file_and_a_table_in_the_way(tmp_path, capsys):
    status, _, err = cli(capsys, "explore", tmp_path / "none.toml")
    assert status == 2 and "none.toml: no such file" in err
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "points.parquet").write_bytes(b"mine")
    space = tmp_path / "s.toml"
    space.write_text(SPACE)
    status, _, err = cli(capsys, "explore", space, "--out", tmp_path / "o")
    assert status == 2 and "--resume to continue it" in err
    assert (tmp_path / "o" / "points.parquet").read_bytes() == b"mine"
