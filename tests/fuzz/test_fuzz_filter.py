"""Fuzzing ``spikekal filter`` with random CSV files and options: every run filters (finite
estimates, one row per data row) or ends with one error line, and a failing run leaves
an existing output as it was. The inputs include extreme but finite numbers (data, time
steps and options up to 1e300 and down to 1e-300), digits that are not ASCII, ``1_000``,
odd separators inside a row, and column names that collide (``X``, ``VX``, ``true_VX``)."""
import csv
import io
import math
import os
import tempfile
from pathlib import Path

from hypothesis import strategies as st

from tests.support.fuzzing import assert_documented_end, budgets, cli, run_property

OBSERVED = ["x", "y", "X1", "pos", "\u00fc", " z ", "X", "VX"]
ODD_NAMES = ["", " ", "t", "x", "a,b", "true_", "true_q", "VX", "true_VX", "true_VVX"]
GARBAGE = ["", "", "nan", "inf", "-inf", "1e400", "-1e-400", "abc", "1,5", '"2"', "0x10", " 3 ",
           "1_000", "\u0661\u0662", "\uff11", "1\x0c2", "1\u20282", "1e300", "-1e-300", "2\x0b"]


@st.composite
def numeric_column(draw, rows, extreme):
    """A column a user might have: noisy, constant, a ramp, or at some extreme scale."""
    kind = draw(st.sampled_from(["noisy", "noisy", "noisy", "constant", "ramp", "steps"]
                                if extreme else ["noisy"]))
    exponent = draw(st.sampled_from([-74, 74, -80, 80, -200, 200, 300, 308, -300, -320])
                    if extreme else st.integers(-3, 3))
    base = [draw(st.floats(-3, 3)) for _ in range(rows)]
    scale = 10.0 ** exponent
    values = {"noisy": [scale * (0.1 * i + b) for i, b in enumerate(base)],
              "constant": [scale] * rows, "ramp": [scale * i for i in range(rows)],
              "steps": [scale * round(b) for b in base]}[kind]
    missing = draw(st.sets(st.integers(0, max(rows - 1, 0)), max_size=3))
    return ["" if i in missing else repr(v) for i, v in enumerate(values)]


@st.composite
def csv_file(draw, damaged: bool):
    """A well-formed file (a time column, observations, some of their truth), or with
    ``damaged`` one with odd names, sizes, scales, cells or bytes."""
    observed = draw(st.lists(st.sampled_from(OBSERVED), min_size=1, max_size=3, unique=True))
    header = (["t"] if not damaged or draw(st.booleans()) else []) + observed
    header += [f"true_{name.strip()}" for name in observed if draw(st.booleans())]
    if damaged and draw(st.booleans()):
        header.insert(draw(st.integers(0, len(header))), draw(st.sampled_from(ODD_NAMES)))
    rows = draw(st.integers(0, 40) if damaged else st.integers(20, 40))
    dt = draw(st.sampled_from([0.1, 1.0, 0.0, -0.1, 1e-300, 1e300, 1e-70, 1e70]) if damaged
              else st.just(0.1))
    columns = [[repr(i * dt) for i in range(rows)] if name == "t"
               else draw(numeric_column(rows, damaged and draw(st.booleans())))
               for name in header]
    table = [header] + [list(row) for row in zip(*columns, strict=True)]
    for _ in range(draw(st.integers(0, 2)) if damaged else 0):
        if len(table) > 1:
            row = table[draw(st.integers(1, len(table) - 1))]
            if draw(st.booleans()) and row:
                row[draw(st.integers(0, len(row) - 1))] = draw(st.sampled_from(GARBAGE))
            else:
                row.append(draw(st.sampled_from(GARBAGE)))
    text = io.StringIO()
    csv.writer(text).writerows(table)
    prefix = draw(st.sampled_from([b"", b"\xef\xbb\xbf", b"\xff"]) if damaged
                  else st.sampled_from([b"", b"\xef\xbb\xbf"]))
    return prefix + text.getvalue().encode()


OPTIONS = st.lists(st.sampled_from([
    ["--model", "lorenz"], ["--dt", "0.1"], ["--q", "0"], ["--q", "1"], ["--r", "0.5"],
    ["--q", "1", "--r", "1"], ["--dt", "0"], ["--dt", "nan"], ["--r", "0"], ["--q", "inf"],
    ["--dt", "1e300"], ["--dt", "1e-70"], ["--q", "1e300"], ["--q", "1e-300", "--r", "1e-300"],
    ["--r", "1e75"], ["--q", "1_0"], ["--dt", "\u0661"],
]), max_size=2).map(lambda parts: [word for part in parts for word in part])


def filters_or_reports(case) -> None:
    data, options = case
    with tempfile.TemporaryDirectory() as tmp:
        path, out = Path(tmp, "in.csv"), Path(tmp, "est.csv")
        path.write_bytes(data)
        out.write_text("earlier estimates\n")
        status, _, err = cli(["filter", path, *options, "--out", out])
        assert_documented_end("filter", status, err, (0, 2))
        assert path.read_bytes() == data
        assert sorted(os.listdir(tmp)) == ["est.csv", "in.csv"]
        if status != 0:
            assert out.read_text() == "earlier estimates\n"
            return
        rows = list(csv.reader(out.open()))     # a diverged method's cells are empty
        assert len(rows) >= 3 and all(v == "" or math.isfinite(float(v))
                                      for row in rows[1:] for v in row)


def _noise(scale: float) -> bytes:
    rows = "".join(f"{0.1 * i:.1f},{scale * v!r}\n" for i, v in enumerate(
        [0.5, -1.2, 2.2, 0.1, -0.7, 1.9, -2.4, 0.8, 0.3, -1.1] * 4))
    return ("t,x\n" + rows).encode()


# Found by fuzzing: with --model lorenz on data far from the Lorenz system's range,
# Spike-Kal's set-up failed on a diverged steady-state gain (ValueError: NaN to integer)
# and NumPy's overflow warnings filled stderr; on noise, methods diverged silently.
REGRESSIONS = [(_noise(1.0), ["--model", "lorenz"]), (_noise(3000.0), ["--model", "lorenz"])]


@budgets(slow=1000, default=100)
def test_random_csv_files_filter_or_report(examples):
    files = st.one_of(csv_file(damaged=False), csv_file(damaged=True))
    options = st.one_of(st.just([]), OPTIONS)
    run_property("filter-csv", examples, st.tuples(files, options), filters_or_reports,
                 REGRESSIONS)
