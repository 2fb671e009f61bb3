"""The range analysis of docs/fixed-point.md: per scenario and quantity, the format, the
largest magnitude the golden model produced over the seeds against the largest its
32-bit word holds, and the saturations counted.

``python -m spikekal.models.fixedpoint.ranges [--seeds N]`` prints the table in Markdown.
"""
from __future__ import annotations

import argparse
import math
import sys

from spikekal.models.scenarios import BASE_NAMES


def measure(scenarios=BASE_NAMES, seeds: int = 10, progress=None) -> dict:
    """scenario -> quantity -> {"q": fraction bits seen, "peak": largest magnitude,
    "headroom": least log2(limit / peak) of a seed, "saturations"} over seeds 0..seeds-1.
    The data-dependent formats (q_x, q_p, q_psi, q_n) may differ between seeds."""
    from spikekal.models.config import config_for
    from spikekal.models.fixedpoint.kernels import quantities
    from spikekal.models.fixedpoint.golden import build_program, run_golden
    from spikekal.models.scenarios import make

    out = {}
    for name in scenarios:
        table: dict[str, dict] = {}
        for seed in range(seeds):
            if progress:
                progress(f"{name} seed {seed}")
            scenario = make(name, seed)
            cfg = config_for(scenario)
            run = run_golden(build_program(scenario, cfg))
            for quantity, q in quantities(cfg).items():
                row = table.setdefault(quantity, {"q": set(), "peak": 0.0, "headroom": math.inf,
                                                  "saturations": 0})
                peak = run.peaks.get(quantity, 0.0)
                row["q"].add(q)
                row["peak"] = max(row["peak"], peak)
                if peak > 0:
                    row["headroom"] = min(row["headroom"], math.log2(2.0 ** (31 - q) / peak))
                row["saturations"] += run.saturations.get(quantity, 0)
        out[name] = {k: v for k, v in table.items() if v["peak"] > 0 or v["saturations"]}
    return out


def _formats(qs: set) -> str:
    return " / ".join(f"Q{31 - q}.{q}" for q in sorted(qs))


def markdown(table: dict, seeds: int) -> str:
    """One Markdown table per scenario."""
    lines = []
    for name, rows in table.items():
        lines += [f"#### {name} ({seeds} seeds)", "",
                  "| quantity | format | largest seen | least headroom | saturations |",
                  "|---|---|---|---|---|"]
        for quantity, r in rows.items():
            lines.append(f"| {quantity} | {_formats(r['q'])} | {r['peak']:.4g} | "
                         f"{r['headroom']:.1f} bits | {r['saturations']} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m spikekal.models.fixedpoint.ranges",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    table = measure(seeds=args.seeds, progress=lambda t: print(t, file=sys.stderr, flush=True))
    print(markdown(table, args.seeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
