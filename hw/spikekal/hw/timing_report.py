"""The text of ``spikekal synth --device``: one table row per design and device, then the
critical paths with their source locations and the flow that measured them."""
from __future__ import annotations

from spikekal.hw.pnr import DEFAULT_ROUTER, SEED_SECONDS, TimingReport


def _used(report: TimingReport, cls: str) -> str:
    if cls not in report.utilisation:
        return "-"
    used, available = report.utilisation[cls]
    return f"{used}/{available} ({100 * used / max(available, 1):.0f} %)"


def _path(report: TimingReport) -> str:
    best = report.best
    if best is None:
        if not report.error:
            return "-"
        logic = report.utilisation.get("logic")
        need = f" ({logic[0]} of {logic[1]} logic cells)" if logic else ""
        return f"does not fit{need}: {report.error}"
    return (f"{best.start.name} -> {best.end.name} ({best.logic_levels} logic levels, "
            f"{best.path_ns:.1f} ns)")


def row(report: TimingReport) -> str:
    """The table row of one report."""
    r = report.resources
    spread = report.spread
    fmax = f"{report.fmax_mhz:.1f}" if report.fmax_mhz is not None else "-"
    spread_text = f"{spread[0]:.1f}-{spread[1]:.1f}" if spread else "-"
    logic = "logic" if "logic" in report.utilisation else "lut"
    cells = [report.design, "-" if report.lanes is None else str(report.lanes),
             report.nfu or "-", report.device, f"{r.get('lut4', 0):g}", f"{r.get('ff', 0):g}",
             f"{r.get('dsp', 0):g}", f"{r.get('bram', 0):g}", _used(report, logic), fmax,
             spread_text, _path(report)]
    return "| " + " | ".join(cells) + " |"


HEADER = ("| design | LANES | NFU | device | LUT4 | FF | DSP | BRAM | logic cells used | "
          "fmax MHz | over seeds | critical path (best seed) |\n"
          "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---|---|")


def render(reports: list[TimingReport]) -> str:
    """The whole report: the table, the paths' ends with their sources, the flow."""
    lines = [HEADER] + [row(r) for r in reports]
    lines += ["", "LUT4: LUT4 cells plus two per carry cell; FF, DSP, BRAM: the design's own "
              "cells (the register-to-register wrapper excluded); logic cells used: the whole "
              "placed design against the part (ECP5 TRELLIS_COMB, iCE40 LCs)."]
    for r in reports:
        best = r.best
        if best is None:
            continue
        lines += ["", f"{r.design}{'' if r.lanes is None else f' LANES {r.lanes}'} on {r.device} "
                  f"({r.part}), seeds {', '.join(str(s.seed) for s in r.seeds)}: "
                  + ", ".join(f"{s.fmax_mhz:.2f}" + ("" if s.router == DEFAULT_ROUTER else
                                                      f" ({s.router})") for s in r.seeds)
                  + " MHz"
                  + (f"; not routed within {SEED_SECONDS} s by either router: seed "
                     f"{', '.join(map(str, r.unrouted))}" if r.unrouted else ""),
                  f"  start: {best.start.name} ({best.start.cell_type}, {best.start.src or '?'})",
                  f"  end:   {best.end.name} ({best.end.cell_type}, {best.end.src or '?'})"]
        other = [r.utilisation[c] for c in ("dsp", "bram", "spram") if c in r.utilisation]
        if other:
            lines.append("  " + ", ".join(f"{cls} {u}/{a}" for cls, (u, a) in zip(
                [c for c in ("dsp", "bram", "spram") if c in r.utilisation], other,
                strict=True)))
    if reports:
        flow = reports[0].flow
        lines += ["", f"flow: {flow.get('versions', {}).get('yosys', '?')}; "
                  f"{flow.get('versions', {}).get('nextpnr', '?')}",
                  f"  yosys -p \"{flow.get('yosys', '')}\"",
                  f"  nextpnr {' '.join(flow.get('nextpnr', []))} (--seed N for each seed"
                  + (f"; {flow['fallback']})" if "fallback" in flow else ")")]
    return "\n".join(lines)
