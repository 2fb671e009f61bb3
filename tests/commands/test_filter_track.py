"""``spikekal filter TRACK.csv`` as a user sees it: the estimated noise and model, the fit
check, the gated outliers with their times, the raw measurements' row, divergence as a
word, the estimates written back in the track's own coordinates."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from spikekal.commands.cli import main
from tests.models.tracking.simulate import track_csv, turning_track


def test_filter_prints_the_front_end_and_the_measurements_row(tmp_path, capsys):
    truth, obs = turning_track(300, seed=3)
    offset = np.array([4.0e6, -2.5e6])               # large coordinates, far from 0
    obs, truth = obs + offset, truth + offset
    obs[150] += [1900.0, -700.0]
    path = track_csv(tmp_path / "g.csv", np.arange(300.0) + 100.0, obs, truth)
    out = tmp_path / "est.csv"
    assert main(["filter", str(path), "--out", str(out)]) == 0
    text, err = capsys.readouterr()
    lines = text.splitlines()
    assert re.match(rf"{re.escape(str(path))}: 300 steps, dt 1 s, model c[va], q ", lines[0])
    assert "noise by maximum likelihood over the innovations" in lines[1]
    assert lines[2].startswith("  fit: NIS mean ")
    assert "gated 1 outliers" in lines[3] and lines[3].endswith("at t = 250 s")
    # the gated step (150) comes after the 100th observation: the teacher's are steps 0-99
    assert lines[4] == ("  Spike-Kal's teacher phase: the first 100 observations (steps 0-99, "
                        "t = 100-199 s; 8 gap classes)")
    assert lines[5].split()[:3] == ["Method", "Neurons", "MSE"]
    assert lines[6].startswith("(measurements)")
    assert [line.split()[0] for line in lines[7:9]] == ["KF", "Adaptive"]
    assert "Traceback" not in err and "site-packages" not in err
    rows = list(csv.reader(out.open()))
    assert rows[0][:3] == ["t", "KF:E", "KF:N"] and len(rows) == 301
    kf = np.array([[float(row[1]), float(row[2])] for row in rows[1:]])
    assert np.sqrt(np.mean((kf - truth) ** 2)) < 15.0     # back in the track's coordinates


def test_a_diverging_method_is_diverged_in_the_table_never_a_number(tmp_path, capsys):
    truth, obs = turning_track(200, seed=1)
    path = track_csv(tmp_path / "d.csv", np.arange(200.0), obs, truth)
    # a process noise far too small for the turn: the SNN Kalman row diverges
    assert main(["filter", str(path), "--q", "1e-6", "--r", "1"]) == 0
    text, err = capsys.readouterr()
    assert "SNN Kalman diverged" in err
    for line in err.splitlines():
        assert " diverged at step " in line and "its estimates from there on are left empty" in line
    for name in [line.split(" diverged")[0].rsplit(": ", 1)[1] for line in err.splitlines()]:
        row = next(line for line in text.splitlines() if line.startswith(name + " "))
        assert row.split()[-2:] == ["diverged", "diverged"], row


@pytest.mark.parametrize("header, rows, words", [
    ("t,lat", ["0,47.0", "1,47.1"], "column 'lat' needs its partner"),
    ("t,lat,lon", ["0,147.0,8.0", "1,147.1,8.1"], "are not degrees of latitude and longitude"),
    ("t,lat,lon,E", ["0,47.0,8.0,1", "1,47.1,8.1,2"], "columns E/N would collide"),
    ("t,x", ["0,1", "1,2", f"{2 + np.pi / 100},3"], "fit no common time step"),
    ("t,x", ["0,1", "1,2", "1000,3"], "resample it to a coarser grid or give --dt"),
])
def test_a_bad_track_is_one_line_naming_the_column(tmp_path, capsys, header, rows, words):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join([header] + rows) + "\n")
    assert main(["filter", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and words in err, err
