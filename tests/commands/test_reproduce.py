"""The reproduce and filter commands: output schema, written files, and every bad input
giving one line on stderr and exit status 2."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.models.scenarios import make

MAIN = {"KF", "Oracle KF", "Adaptive KF", "IMM", "SNN Kalman", "Spike-Kal",
        "Spike-Kal (one-multiply)"}


def cli(capsys, *argv):
    """Run the CLI in-process; returns (status, stdout, stderr)."""
    try:
        status = main(list(argv))
    except SystemExit as exc:           # argparse usage errors
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, err, *words):
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], lines[0]


def test_reproduce_writes_exactly_the_schema(tmp_path, capsys):
    status, out, _ = cli(capsys, "reproduce", "linear", "--seeds", "2", "--steps", "120",
                         "--jobs", "1", "--out", str(tmp_path))
    assert status == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["linear.json"]
    data = json.loads((tmp_path / "linear.json").read_text())
    assert set(data) == {"scenario", "seeds", "methods", "cost_per_step", "wins"}
    assert data["scenario"] == "linear" and data["seeds"] == 2
    assert MAIN <= set(data["methods"])
    for name, row in data["methods"].items():
        assert set(row) == {"neurons", "mse", "mae", "mse_std"}, name
        for key in ("mse", "mae", "mse_std"):
            assert list(row[key]) == ["X", "Y", "Vx", "Vy"]
    assert data["methods"]["KF"]["neurons"] is None
    assert data["methods"]["Spike-Kal"]["neurons"] == 5           # bias neuron and four outputs
    assert data["methods"]["Spike-Kal (decoder only)"]["neurons"] is None
    assert data["methods"]["Spike-Kal (one-multiply)"]["neurons"] is None
    assert data["methods"]["IMM"]["neurons"] is None
    assert set(data["cost_per_step"]) == {"KF", "Spike-Kal (teacher phase)",
                                          "Spike-Kal (after training)"}
    assert set(data["cost_per_step"]["KF"]) == {"macs", "divisions", "nfu"}
    assert [w["against"] for w in data["wins"]] == [
        "Spike-Kal (decoder only)", "Spike-Kal (teacher only)", "Spike-Kal (one-multiply)"]
    for wins in data["wins"]:
        assert wins["method"] == "Spike-Kal"
        assert list(wins["seeds_below"]) == ["X", "Y", "Vx", "Vy"]
        assert all(0 <= v <= 2 for v in wins["seeds_below"].values())
    assert "Spike-Kal below Spike-Kal (one-multiply), seeds of 2: X " in out
    assert "[0.19]" in out and "Oracle KF" in out and "MAE" in out


def test_reproduce_lorenz_rows_are_ekf(tmp_path, capsys):
    status, _, err = cli(capsys, "reproduce", "lorenz", "--seeds", "2", "--steps", "100",
                         "--jobs", "1", "--out", str(tmp_path))
    assert status == 0
    data = json.loads((tmp_path / "lorenz.json").read_text())
    assert {"EKF", "Oracle EKF"} <= set(data["methods"]) and "KF" not in data["methods"]
    assert data["methods"]["Spike-Kal"]["neurons"] == 5           # |x1|, bias and three outputs
    assert list(data["methods"]["EKF"]["mse"]) == ["X1", "X2", "X3"]
    assert "2/2 runs" in err


@pytest.mark.slow      # a local Dask cluster takes seconds to start
def test_seeds_on_a_local_dask_cluster_give_the_serial_tables(tmp_path, capsys):
    tables = []
    for jobs in ("1", "2"):
        out = tmp_path / jobs
        status, _, err = cli(capsys, "reproduce", "lorenz", "--seeds", "3", "--steps", "100",
                             "--jobs", jobs, "--out", str(out))
        assert status == 0 and "3/3 runs" in err
        tables.append(json.loads((out / "lorenz.json").read_text()))
    assert tables[0] == tables[1]


def test_kf_row_is_the_kalman_filter_itself(tmp_path, capsys):
    # The JSON's KF figures are those of running the KF directly on the same seeds.
    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.kalman import make_kf

    cli(capsys, "reproduce", "uav", "--seeds", "2", "--steps", "150", "--jobs", "1",
        "--out", str(tmp_path))
    data = json.loads((tmp_path / "uav.json").read_text())
    mse = []
    for seed in range(2):
        s = make("uav", seed, steps=150)
        est, _ = run_filter(make_kf(s), s)
        mse.append(np.mean((est - s.truth)[:, :2] ** 2, axis=0))
    got = [data["methods"]["KF"]["mse"][k] for k in ("Horizontal", "Vertical")]
    np.testing.assert_allclose(got, np.mean(mse, axis=0), rtol=1e-12)


def test_noise_step_writes_the_step_variant(tmp_path, capsys):
    status, out, _ = cli(capsys, "reproduce", "linear", "--noise-step", "--seeds", "1",
                         "--steps", "80", "--jobs", "1", "--out", str(tmp_path))
    assert status == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["linear-step.json"]
    assert json.loads((tmp_path / "linear-step.json").read_text())["scenario"] == "linear-step"
    assert "[0.19]" not in out          # the paper has no step variant to print beside it


def test_sweep_writes_one_table_per_setting(tmp_path, capsys):
    status, out, _ = cli(capsys, "reproduce", "linear", "--sweep", "--seeds", "1", "--steps", "60",
                         "--jobs", "1", "--out", str(tmp_path))
    assert status == 0
    data = json.loads((tmp_path / "linear-sweep.json").read_text())
    from spikekal.api.tables import SWEEP
    assert [(s["q_mismatch"], s["r_mismatch"]) for s in data["settings"]] == list(SWEEP)
    assert "SNN Kalman" not in data["settings"][0]["methods"]
    assert "mismatch sweep" in out


def test_plot_writes_the_figures(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    status, _, _ = cli(capsys, "reproduce", "uav", "--seeds", "1", "--steps", "60", "--jobs", "1",
                       "--plot", "--out", str(tmp_path))
    assert status == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "uav-error.png", "uav-gain.png", "uav-network-share.png", "uav-trajectories.png",
        "uav.json"]
    for figure in ("uav-gain.png", "uav-error.png"):
        assert (tmp_path / figure).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv,words", [
    (["reproduce", "circle"], ["invalid choice", "circle"]),
    (["reproduce", "linear", "--seeds", "0"], ["--seeds", "at least 1"]),
    (["reproduce", "linear", "--seeds", "-3"], ["--seeds"]),
    (["reproduce", "linear", "--r", "-1"], ["--r", ">= 0"]),
    (["reproduce", "lorenz", "--q", "-0.5"], ["--q", ">= 0"]),
    (["reproduce", "uav", "--r-mismatch", "0"], ["--r-mismatch", "> 0"]),
    (["reproduce", "linear", "--steps", "1"], ["--steps"]),
    (["reproduce", "linear", "--seeds", "ten"], ["--seeds", "invalid int"]),
    (["filter", "x.csv", "--r", "-2"], ["--r", "> 0"]),
])
def test_bad_arguments(argv, words, capsys, tmp_path):
    argv = [a if a != "x.csv" else str(tmp_path / "x.csv") for a in argv]
    out_flag = ["--out", str(tmp_path)] if argv[0] == "reproduce" else []
    status, _, err = cli(capsys, *argv, *out_flag)
    assert_one_line_error(status, err, *words)


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "notadir"
    target.write_text("keep me\n")
    status, _, err = cli(capsys, "reproduce", "linear", "--out", str(target))
    assert_one_line_error(status, err, "not a directory")
    assert target.read_text() == "keep me\n"


CSV_CASES = [
    ("t,x,y\n0,1,2\n0.1,abc,3\n0.2,1,1\n", ["bad.csv:3:2", "not a number", "'abc'"]),
    ("t,x\n0,1\n0.1,2,3\n0.2,1\n", ["bad.csv:3", "expected 2 fields, got 3"]),
    ("t,x\n0,1\n0.1,inf\n0.2,1\n", ["bad.csv:3:2", "not a finite number"]),
    ("", ["bad.csv:1", "empty file"]),
    ("t,x,x\n0,1,1\n0.1,2,2\n", ["bad.csv:1:3", "duplicate column"]),
    ("t,,y\n0,1,1\n0.1,2,2\n", ["bad.csv:1:2", "empty column name"]),
    ("t,x\n0,1\n", ["bad.csv", "at least 2 data rows"]),
    ("t,true_x\n0,1\n0.1,2\n", ["bad.csv", "no observation columns"]),
    ("t,x\n0,1\n,2\n0.2,3\n", ["bad.csv:3:1", "empty time cell"]),
    ("t,x\n0,1\n0.1,2\n0.1,3\n", ["bad.csv", "must increase"]),
    ("x\n1\n2\n3\n", ["bad.csv", "--dt"]),
    ("t,x\n0,\n0.1,\n0.2,\n", ["bad.csv", "every observation cell is empty"]),
    ("t,x,true_x\n0,1,1\n0.1,2,\n0.2,3,3\n", ["bad.csv", "'true_x' has empty cells"]),
]


@pytest.mark.parametrize("text,words", CSV_CASES)
def test_malformed_csv(text, words, tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    status, _, err = cli(capsys, "filter", str(path))
    assert_one_line_error(status, err, *words)


def test_filter_bad_model_shape_and_missing_file(tmp_path, capsys):
    path = tmp_path / "two.csv"
    path.write_text("t,x,y\n0,1,2\n0.1,1,2\n0.2,1,2\n")
    assert_one_line_error(*cli(capsys, "filter", str(path), "--model", "lorenz")[::2],
                          "exactly 1 observation column")
    assert_one_line_error(*cli(capsys, "filter", str(tmp_path / "none.csv"))[::2], "cannot read")
    assert_one_line_error(*cli(capsys, "filter", str(path), "--dt", "0")[::2], "--dt")


def test_bad_input_through_the_installed_entry_point(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,x\n0,1\n0.1,one\n")
    proc = subprocess.run([sys.executable, "-m", "spikekal", "filter", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and f"{path}:3:2: not a number" in proc.stderr


def test_filter_a_csv_with_truth_and_missed_frames(tmp_path, capsys):
    s = make("linear", 2, steps=400)
    path = tmp_path / "track.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "X", "Y", "true_X", "true_Y"])
        for i in range(s.T):
            obs = ["", ""] if i % 50 == 7 else [repr(float(v)) for v in s.obs[i]]
            w.writerow([f"{i * s.dt:.2f}", *obs, *(repr(float(v)) for v in s.truth[i, :2])])
    out_path = tmp_path / "est.csv"
    status, out, _ = cli(capsys, "filter", str(path), "--out", str(out_path))
    assert status == 0
    assert "MSE X" in out and "Spike-Kal" in out and "Oracle" not in out
    assert "\nIMM " in out and "\nSpike-Kal (one-multiply) " in out
    rows = list(csv.reader(out_path.open()))
    assert rows[0][:3] == ["t", "KF:X", "KF:Y"] and len(rows) == 401
    kf_x = np.array([float(r[1]) for r in rows[1:]])
    assert np.mean((kf_x - s.truth[:, 0]) ** 2) < 0.5 * np.var(s.obs[:, 0] - s.truth[:, 0]) + 1.0


def test_cv_noise_estimate_recovers_q_and_r():
    from spikekal.models.tracking.noise import fit_noise

    s = make("linear", 0, q=1.5, r=1.6, steps=5000)
    fit = fit_noise(s.obs, s.dt, ("cv",))
    assert np.allclose(fit.q, 1.5, rtol=0.25) and np.allclose(fit.r, 1.6, rtol=0.05), fit
