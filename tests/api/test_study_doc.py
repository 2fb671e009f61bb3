"""The worked study's tables in docs/exploration.md are the measured table kept beside
them (docs/figures/study-points.csv, written by `spikekal explore examples/study.toml`;
the study takes about 24 minutes on two cores), row for row."""
import csv

from tests.support.paths import DOCS

MEASURED = DOCS / "figures" / "study-points.csv"
LANES = ("1", "2", "4", "8")


def _rows() -> list[dict]:
    with MEASURED.open(newline="") as f:
        return list(csv.DictReader(f))


def _one(rows: list[dict], **knobs) -> dict:
    """The row of ``knobs`` (the study measures each once)."""
    (row,) = [r for r in rows if all(r[k] == v for k, v in knobs.items())]
    return row


def hardware_lines(rows: list[dict]) -> list[str]:
    """A line per machine (LANES x weight width): its area and clock."""
    lines = []
    for lanes in LANES:
        for w_bits in ("12", "16"):
            r = _one(rows, scenario="linear", lanes=lanes, ticks="4", w_bits=w_bits)
            lines.append(f"| {lanes} | {w_bits} | {int(r['luts']):,} | {int(r['ffs']):,} | "
                         f"{r['dsps']} | {int(float(r['brams']))} | "
                         f"{float(r['fmax_mhz']):.1f} MHz | {float(r['hardware_s']):.0f} s |")
    return lines


def point_lines(rows: list[dict]) -> list[str]:
    """A line per scenario, ticks and weight width: the accuracy (LANES change no
    result), cycles and microseconds per LANES, energy at LANES 1 and 8, and the LANES
    on the scenario's front."""
    lines = []
    for scenario in ("linear", "lorenz", "uav"):
        for ticks in ("4", "8", "16"):
            for w_bits in ("12", "16"):
                by = {lanes: _one(rows, scenario=scenario, lanes=lanes, ticks=ticks,
                                  w_bits=w_bits) for lanes in LANES}
                ratios = {f"{float(r['ratio_kf']):.4f}" for r in by.values()}
                assert len(ratios) == 1, (scenario, ticks, w_bits, ratios)
                cycles = " / ".join(f"{float(by[n]['cycles']):,.0f}" for n in ("1", "8"))
                us = " / ".join(f"{float(by[n]['us_per_step']):.1f}" for n in LANES)
                nj = " / ".join(f"{float(by[n]['nj']):.1f}" for n in ("1", "8"))
                front = ", ".join(n for n in LANES if by[n]["pareto"] == "True") or "-"
                lines.append(f"| {scenario} | {ticks} | {w_bits} | {ratios.pop()} | {cycles} "
                             f"| {us} | {nj} | {front} |")
    return lines


def test_the_study_is_the_whole_space_measured():
    rows = _rows()
    assert len(rows) == 72 and {r["status"] for r in rows} == {"ok"}
    assert {r["hardware"] for r in rows} == {"pnr ecp5-25k x1"}
    assert len({r["code_version"] for r in rows}) == 1


def test_the_documented_study_tables_are_the_measured_table():
    text = (DOCS / "exploration.md").read_text()
    rows = _rows()
    for line in hardware_lines(rows) + point_lines(rows):
        assert line in text, line
