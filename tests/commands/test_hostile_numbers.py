"""Hostile numbers in every command that reads them: extreme but finite values, digits
that are not ASCII, ``1_000``, CSV rows cut by odd separators, column names that
collide, a CSV with ground truth, and the Python API given nonsense.

One test per row of the "Numbers" table of docs/robustness.md, which names them
(``test_the_robustness_table_names_only_tests_that_exist`` checks it). Each asserts the
documented outcome: one line and status 2 where the input is wrong, the right result
where it is merely unusual.
"""
import csv
import json
import math

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.errors import UserError


def run(capfd, *argv):
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exc:                    # argparse: a usage error
        assert isinstance(exc.code, int)
        status = exc.code
    out, err = capfd.readouterr()
    return status, out, err


def one_error(status, err, prog, expected):
    assert (status, err) == (2, f"spikekal {prog}: error: {expected}\n")


def noisy_csv(path, t, header="t,x", n=200, seed=0, extra=None):
    """A noisy ramp observed at times ``t`` (``extra(i)`` appends cells to row i)."""
    rng = np.random.default_rng(seed)
    x = 0.1 * np.arange(n) + rng.standard_normal(n)
    rows = "".join(f"{float(t[i])!r},{float(x[i])!r}" + (extra(i) if extra else "") + "\n"
                   for i in range(n))
    path.write_text(header + "\n" + rows)
    return path


@pytest.fixture
def plain(tmp_path):
    return noisy_csv(tmp_path / "plain.csv", 0.1 * np.arange(200))


# ---- extreme but finite numbers -------------------------------------------------------

@pytest.mark.parametrize("argv, message", [
    (["filter", "{t1e300}"], "{t1e300}: column 't' steps by 1e+300; the time step must be "
                             "between 1e-75 and 1e+75 (rescale the column, e.g. to other "
                             "units, or give --dt)"),
    (["filter", "{plain}", "--dt", "1e300"], "--dt 1e+300: must be between 1e-75 and 1e+75 "
                                             "(the filters square it and some square that)"),
    (["filter", "{plain}", "--q", "1e300"], "--q 1e+300: must be between 1e-75 and 1e+75 "
                                            "(the filters square it and some square that)"),
    (["filter", "{plain}", "--q", "1e-300", "--r", "1e-300"],
     "--q 1e-300: must be between 1e-75 and 1e+75 (the filters square it and some square "
     "that)"),
    (["run", "lorenz", "--obs", "{plain}", "--dt", "1e300"],
     "--dt 1e+300: must be between 1e-75 and 1e+75 (the filters square it and some square "
     "that)"),
    (["compile", "linear", "--obs", "{t1em300}", "-o", "{elf}"],
     "{t1em300}: column 't' steps by 1e-300; the time step must be between 1e-75 and 1e+75 "
     "(rescale the column, e.g. to other units, or give --dt)"),
    (["reproduce", "linear", "--seeds", "1", "--r", "1e300", "--steps", "50", "--out", "{out}"],
     "--r 1e+300: must be 0 or between 1e-75 and 1e+75 (the filters square it and some "
     "square that)"),
    (["reproduce", "linear", "--q-mismatch", "1e300", "--out", "{out}"],
     "--q-mismatch 1e+300: must be between 1e-75 and 1e+75"),
])
def test_extreme_numbers_are_refused_in_one_line(tmp_path, capfd, plain, argv, message):
    names = {"plain": plain, "elf": tmp_path / "x.elf", "out": tmp_path / "results",
             "t1e300": noisy_csv(tmp_path / "t1e300.csv", 1e300 * np.arange(200)),
             "t1em300": noisy_csv(tmp_path / "t1em300.csv", 1e-300 * np.arange(200))}
    status, out, err = run(capfd, *(word.format(**names) for word in argv))
    one_error(status, err, argv[0], message.format(**names))
    assert out == "" and not (tmp_path / "x.elf").exists()
    assert not (tmp_path / "results").exists() or not list((tmp_path / "results").iterdir())


@pytest.mark.parametrize("dt", [1e-70, 1.0, 1e70])
def test_the_noise_fit_scales_with_the_time_step(plain, dt):
    """In units of the time step: r is the same at any dt, q scales as dt^-1.5 (its
    variance over a step, q^2 dt^3, is what the data shows)."""
    from spikekal.models.observations import read_csv
    from spikekal.models.tracking.noise import fit_noise

    _, columns = read_csv(plain)
    obs = columns["x"][:, None]
    one, fit = fit_noise(obs, 1.0, ("cv",)), fit_noise(obs, dt, ("cv",))
    assert fit.r[0] == pytest.approx(one.r[0], rel=1e-9)
    assert fit.q[0] == pytest.approx(one.q[0] * dt ** -1.5, rel=1e-9)


@pytest.mark.parametrize("dt", ["1e-70", "1e70"])
def test_filter_works_at_extreme_time_steps_within_the_range(capfd, plain, tmp_path, dt):
    out = tmp_path / "est.csv"
    status, text, err = run(capfd, "filter", plain, "--dt", dt, "--out", out)
    # SNN Kalman is not invariant to the time unit: at 1e70 s its estimate leaves the
    # data by 1e138 (main printed that as a number; it is now reported as diverged)
    diverging = {"1e-70": [], "1e70": ["SNN Kalman"]}[dt]
    assert status == 0 and f"dt {float(dt):g} s" in text
    assert [line.split(" diverged")[0] for line in err.splitlines()] == [
        f"spikekal filter: warning: {name}" for name in diverging]
    rows = list(csv.reader(out.open()))
    assert len(rows) == 201
    for column, name in enumerate(rows[0][1:], 1):
        cells = [row[column] for row in rows[1:]]
        if name.split(":")[0] not in diverging:
            assert all(np.isfinite(float(cell)) for cell in cells), name


def test_numpy_warnings_are_one_line_after_a_run_and_dropped_after_an_error(monkeypatch,
                                                                           capfd):
    import spikekal.commands.compare

    def overflowing(args):
        np.float64(1e308) * 10                     # RuntimeWarning: overflow
        if args.trace_a == "fail":
            raise UserError("the real problem")
        return 0
    monkeypatch.setattr(spikekal.commands.compare, "run_command", overflowing)
    status, _, err = run(capfd, "compare", "ok", "b")
    line = overflowing.__code__.co_firstlineno + 1
    assert (status, err) == (0, "spikekal compare: warning: overflow encountered in scalar "
                                f"multiply ({__file__}:{line})\n")
    one_error(*run(capfd, "compare", "fail", "b")[::2], "compare", "the real problem")


def test_a_scenario_past_the_fixed_point_is_one_line_with_short_numbers(tmp_path, capfd):
    big = noisy_csv(tmp_path / "big.csv", 0.1 * np.arange(200))
    rows = [line.split(",") for line in big.read_text().splitlines()]
    big.write_text("t,x\n" + "".join(f"{t},{float(x) * 1e20!r}\n" for t, x in rows[1:]))
    status, _, err = run(capfd, "compile", "linear", "--obs", big, "-o", tmp_path / "x.elf")
    assert status == 2 and err.count("\n") == 1
    assert err.startswith("spikekal compile: error: this scenario does not fit the "
                          "fixed-point formats: ")
    assert max(len(word) for word in err.split()) < 40          # no 150-digit integers
    from spikekal.models.fixedpoint.ir import RangeError, check32
    with pytest.raises(RangeError, match=r"^w = 3e\+150 is not a 32-bit integer$"):
        check32(3 * 10 ** 150, "w")


@pytest.mark.slow
def test_reproduce_past_the_fixed_point_leaves_its_row_out_saying_why(tmp_path, capfd):
    status, out, err = run(capfd, "reproduce", "linear", "--seeds", "1", "--r", "1e75",
                           "--steps", "50", "--jobs", "1", "--out", tmp_path)
    assert status == 0 and "Spike-Kal (fixed point)" not in out
    warning = [line for line in err.splitlines() if "warning" in line]
    assert warning == ["spikekal reproduce: warning: linear: row Spike-Kal (fixed point) left "
                       "out (1 of 1 runs): this scenario does not fit the fixed-point formats: "
                       "a covariance constant = 3e+150 is not a 32-bit integer"]
    table = json.loads((tmp_path / "linear.json").read_text())
    assert "Spike-Kal (fixed point)" not in table["methods"] and "KF" in table["methods"]


# ---- digits that are not ASCII, 1_000 -----------------------------------------------------

@pytest.mark.parametrize("field", ["x1\u00b2 0x1", "nfu \u00b2", "x\u0661 0x1"])
def test_compare_refuses_a_field_with_a_digit_that_is_not_ascii(tmp_path, capfd, field):
    line = "core   0: 3 0x80000000 (0x00000513)"
    good, bad = tmp_path / "a.trace", tmp_path / "b.trace"
    good.write_text(line + " x10 0x00000000\n")
    bad.write_text(f"{line} {field}\n")
    status, out, err = run(capfd, "compare", good, bad)
    word = field.split()[0]
    one_error(status, err, "compare", f"{bad}:1: unexpected field {word!r} in commit line")
    assert out == ""


@pytest.mark.parametrize("argv, message", [
    (["run", "linear", "--steps", "1_000"], "argument --steps: invalid int value: '1_000'"),
    (["filter", "x.csv", "--q", "\u0661"], "argument --q: invalid float value: '\u0661'"),
    (["sim", "x.elf", "--max-insns", "\u0661\u0660"],
     "argument --max-insns: invalid int value: '\u0661\u0660'"),
    (["sim", "x.elf", "--ram-size", "\u0661K"],
     "--ram-size '\u0661K': expected a byte count such as 262144, 0x40000 or 256K"),
    (["asm", "x.s", "--text-base", "0x8000_0000"], "--text-base '0x8000_0000': expected an "
                                                   "address such as 0x80000000"),
    (["disasm", "x.elf", "--base", "1_0"], "--base 1_0: not an integer address"),
])
def test_options_take_plain_ascii_numbers_only(capfd, argv, message):
    one_error(*run(capfd, *argv)[::2], argv[0], message)


@pytest.mark.parametrize("cell", ["1_000", "\u0661\u0662", "\uff11"])
def test_a_csv_cell_takes_plain_ascii_numbers_only(tmp_path, capfd, cell):
    path = tmp_path / "n.csv"
    path.write_text(f"t,x\n0,1\n0.1,{cell}\n0.2,3\n")
    one_error(*run(capfd, "filter", path)[::2], "filter",
              f"{path}:3:2: not a number: {cell!r} (column 'x')")


def test_the_assembler_reads_ascii_digits_only(tmp_path, capfd):
    src = tmp_path / "u.s"
    src.write_text("_start: li a0, \u0661\u0662\n")
    status, _, err = run(capfd, "asm", src, "-o", tmp_path / "u.elf")
    assert (status, err) == (1, f"{src}:1:16: error: unexpected character '\u0661'\n")
    assert not (tmp_path / "u.elf").exists()


@pytest.mark.parametrize("separator", ["\f", "\v", "\u2028", "\u0085", "\x1c"])
def test_a_csv_row_ends_at_a_line_break_only(tmp_path, capfd, separator):
    path = tmp_path / "s.csv"
    path.write_text(f"t,x\n0,1\n0.1,2{separator}3\n0.2,3\n")
    one_error(*run(capfd, "filter", path)[::2], "filter",
              f"{path}:3:2: not a number: {'2' + separator + '3'!r} (column 'x')")


# ---- column names that collide, a CSV with truth ------------------------------------------

def test_a_velocity_named_like_an_observation_column_is_refused(tmp_path, capfd):
    path = noisy_csv(tmp_path / "c.csv", 0.1 * np.arange(200), "t,X,VX,true_X,true_VX",
                     extra=lambda i: f",{0.5 * i},{0.1 * i},0.0")
    one_error(*run(capfd, "filter", path)[::2], "filter",
              f"{path}: column 'VX' is an observation, and model cv also names the velocity "
              "of column 'X' 'VX' (so true_VX would be both); rename column 'VX'")
    status, _, err = run(capfd, "compile", "linear", "--obs", path, "-o", tmp_path / "x.elf")
    assert status == 2 and "column 'VX' is an observation" in err


def test_a_csv_with_truth_gets_the_accuracy_table_without_the_oracle(tmp_path, capfd):
    """run --obs on a CSV with true_* columns (it crashed after the whole run); run.json
    records the run's settings."""
    from spikekal.models.scenarios import make

    s = make("linear", 3, steps=60)
    path = tmp_path / "truth.csv"
    path.write_text("t,x,y,true_x,true_y\n" + "".join(
        f"{i * s.dt:.4f}," + ",".join(repr(float(v)) for v in (*s.obs[i], *s.truth[i, :2]))
        + "\n" for i in range(60)))
    out = tmp_path / "r"
    status, text, _ = run(capfd, "run", "linear", "--obs", path, "--lanes", "2", "--out", out)
    assert status == 0
    rows = [line.split()[0] for line in text.splitlines()
            if line.startswith(("Spike", "KF", "Oracle"))]
    assert rows == ["Spike-Kal", "Spike-Kal", "KF"]
    assert ("(no Oracle KF row: the oracle is told the true noise of every step, and the true "
            "noise of this data is unknown)") in text
    summary = json.loads((out / "run.json").read_text())
    assert {k: summary[k] for k in ("scenario", "seed", "obs", "engine", "lanes", "no_nfu",
                                    "variant", "steps", "equal")} == {
        "scenario": "linear", "seed": None, "obs": str(path), "engine": "iss", "lanes": 2,
        "no_nfu": False, "variant": "spikekal", "steps": 60, "equal": True}
    assert set(summary["accuracy"]) == {"Spike-Kal (fixed point, machine)", "Spike-Kal (float)",
                                        "KF"}
    assert all(math.isfinite(v) for mse in summary["accuracy"].values() for v in mse)


@pytest.mark.slow
def test_a_lorenz_csv_with_truth_gets_the_table_without_the_oracle(tmp_path, capfd):
    from spikekal.models.scenarios import make

    s = make("lorenz", 1, steps=80)
    path = tmp_path / "lorenz.csv"
    path.write_text("t,x,true_X1\n" + "".join(
        f"{i * s.dt:.4f},{float(s.obs[i, 0])!r},{float(s.truth[i, 0])!r}\n" for i in range(80)))
    status, text, _ = run(capfd, "run", "lorenz", "--obs", path)
    assert status == 0 and "(no Oracle EKF row" in text
    assert not [line for line in text.splitlines() if line.startswith("Oracle")]
    assert "EKF" in text and "MSE over the run" in text


@pytest.mark.slow
def test_run_records_the_seed_of_a_named_scenario(tmp_path, capfd):
    out = tmp_path / "r"
    status, _, _ = run(capfd, "run", "uav", "--seed", "4", "--steps", "20", "--no-nfu",
                       "--out", out)
    summary = json.loads((out / "run.json").read_text())
    assert status == 0 and (summary["seed"], summary["obs"], summary["no_nfu"]) == (4, None, True)


def test_seed_goes_with_a_named_scenario_only(tmp_path, capfd, plain):
    one_error(*run(capfd, "compile", "linear", "--obs", plain, "--seed", "3", "-o",
                   tmp_path / "x.elf")[::2], "compile",
              "--seed goes with a named scenario (--obs gives the data itself)")


# ---- the Python API --------------------------------------------------------------------

@pytest.mark.parametrize("options, message", [
    (dict(steps=-5), "steps=-5: must be a whole number from 1 to 3000 (the steps of scenario "
                     "linear)"),
    (dict(steps=0), "steps=0: must be a whole number from 1 to 3000"),
    (dict(steps=10 ** 6), "steps=1000000: must be a whole number from 1 to 3000"),
    (dict(steps=2.5), "steps=2.5: must be a whole number"),
    (dict(engine="bogus"), "engine 'bogus': expected one of iss, pysim, verilator"),
    (dict(lanes=3), "lanes 3: expected 1, 2, 4 or 8"),
    (dict(variant="ekf"), "variant 'ekf': expected one of spikekal, kf"),
])
def test_run_on_machine_refuses_nonsense_before_any_work(monkeypatch, options, message):
    import spikekal.api.compile
    from spikekal.api.machine import run_on_machine
    from spikekal.models.scenarios import make

    def no_work(*args, **kwargs):
        raise AssertionError("compiled although an argument was out of range")
    monkeypatch.setattr(spikekal.api.compile, "compile_program", no_work)
    with pytest.raises(UserError) as info:
        run_on_machine(make("linear", 0), **options)
    assert str(info.value).startswith(message)


def test_compile_filter_and_build_program_refuse_a_step_count_out_of_range():
    from spikekal.api import build_program, compile_filter
    from spikekal.models.scenarios import make

    scenario = make("linear", 0, steps=40)
    for call in (lambda: compile_filter(scenario, steps=-5),
                 lambda: build_program(scenario, steps=41)):
        with pytest.raises(UserError, match=r"must be a whole number from 1 to 40"):
            call()
