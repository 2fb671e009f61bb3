"""``spikekal run SCENARIO`` (or ``--model FILE``): Spike-Kal on the machine, checked bit for bit
(``spikekal.api.run_on_machine``): the accuracy (the machine's fixed point beside the
float Spike-Kal, the KF/EKF and the oracle) and the cost tables. A mismatch names the
first divergence and exits 1."""
from __future__ import annotations

import json

from spikekal.commands.options import (add_data_arguments, add_lanes_argument, ram_size_from,
                                       scenario_from)
from spikekal.engines.simulate import ENGINES
from spikekal.errors import UserError

HELP = ("run Spike-Kal as firmware on the ISS or the RTL and check it bit for bit against the "
        "golden model")


def add_arguments(parser) -> None:
    add_data_arguments(parser)
    parser.add_argument("--engine", choices=ENGINES, default="iss",
                        help="iss (default), pysim (the RTL, cycle by cycle) or verilator")
    add_lanes_argument(parser, 1, "NFU LANES (1, 2, 4, 8): the same results, other cycles")
    parser.add_argument("--no-nfu", action="store_true",
                        help="the network in plain RV32IM instructions (the same results)")
    parser.add_argument("--trace", action="store_true",
                        help="record the commit trace, to show the instructions before a "
                             "divergence")
    parser.add_argument("--out", metavar="DIR", help="write run.json, steps.csv and steps.npz here")
    parser.add_argument("--plot", action="store_true",
                        help="with --out: also the trajectories (PNG)")


def run_command(args) -> int:
    from spikekal.api import run_on_machine
    from spikekal.api.machine import accuracy_table
    from spikekal.commands.progress import StageLines
    from spikekal.files import check_folder

    if args.plot and not args.out:
        raise UserError("--plot needs --out DIR (the figures are written there)")
    if args.out:
        check_folder("--out", args.out)
    if args.plot:
        from spikekal.analysis import plots
        plots.pyplot()
    scenario, what = scenario_from(args)
    say = StageLines(f"run {what}")
    result = run_on_machine(scenario, engine=args.engine, lanes=args.lanes, steps=args.steps,
                            no_nfu=args.no_nfu, trace=args.trace, progress=say,
                            ram_size=ram_size_from(args))
    say.done()
    result.accuracy = accuracy_table(result)
    print(report(result, what, args.no_nfu), flush=True)
    if args.out:
        _write(args.out, result, args.plot)
    return 0 if result.equal else 1


def report(result, what: str, no_nfu: bool) -> str:
    """The tables ``spikekal run`` prints."""
    g, costs = result.golden, result.costs
    lines = [f"== Spike-Kal on the machine: {what}, {g.layout.steps} steps, engine "
             f"{result.engine}, LANES {result.lanes}{', network in software' if no_nfu else ''}"
             " =="]
    if result.equal:
        lines.append(f"bit for bit: the machine's {len(g.words)} host-trace words (x and K of "
                     "every step, then the learnt state) equal the golden model's")
    else:
        d = result.divergence
        assert d is not None, "a run that differs has its first divergence"

        def value(v):
            return "missing" if v is None else f"{v} ({v * d.scale:.6g})"
        index = d.index
        index = ("" if index is None else "".join(f"[{i}]" for i in index)
                 if isinstance(index, tuple) else f"[{index}]")
        lines.append(f"MISMATCH at word {d.word}: step {d.step}, {d.quantity}{index}: "
                     f"golden {value(d.golden)}, machine {value(d.machine)}")
        lines += ["  " + row for row in d.context]
    if result.accuracy:
        states = result.scenario.reported_names
        lines += ["", f"{'MSE over the run':34s}" + "".join(f"{s:>12s}" for s in states)]
        lines += [f"{name:34s}" + "".join(f"{v:12.4f}" for v in mse)
                  for name, mse in result.accuracy.items()]
    lines += ["", "Cost (cycles from the engine's counters):"]
    for name, phase in costs.phases.items():
        lines.append(f"  {name:16s} {phase.instructions_per_step:9.0f} instructions/step "
                     f"{phase.cycles_per_step:9.0f} cycles/step  ({phase.steps} steps)")
    lines.append(f"  CPI {costs.cpi:.2f}, NFU {100 * costs.nfu_share:.1f} % of the cycles, "
                 f"code {costs.code_bytes} bytes, data {costs.data_bytes} bytes, RAM "
                 f"{result.build.ram_size // 1024} KiB")
    if g.saturations:
        lines.append("  saturations: "
                     + ", ".join(f"{q} {n}" for q, n in sorted(g.saturations.items())))
    return "\n".join(lines)


def _write(folder: str, result, plot: bool) -> None:
    """run.json (summary), steps.csv and steps.npz (per step x and K of the machine)."""
    import io
    from pathlib import Path

    import numpy as np

    from spikekal.files import write_file
    from spikekal.models.fixedpoint.golden import decode

    x, K, _ = decode(result.words, result.golden.layout, result.config)
    out = Path(folder)
    write_file(out / "run.json", json.dumps(result.summary(), indent=2, default=str) + "\n")
    n, m = result.scenario.n, result.scenario.m
    names = ([f"x_{s}" for s in result.scenario.state_names]
             + [f"K_{i}_{j}" for i in range(n) for j in range(m)])
    table = np.hstack([x, K.reshape(len(K), -1)])
    text = "step," + ",".join(names) + "\n" + "".join(
        f"{t}," + ",".join(f"{v:.9g}" for v in row) + "\n" for t, row in enumerate(table))
    write_file(out / "steps.csv", text)
    buffer = io.BytesIO()
    np.savez(buffer, x=x, K=K, words=np.asarray(result.words, dtype=np.uint32))
    write_file(out / "steps.npz", buffer.getvalue())
    print(f"wrote {out / 'run.json'}, {out / 'steps.csv'}, {out / 'steps.npz'}")
    if plot:
        from spikekal.analysis import plots
        path = plots.machine_figure(out, result.scenario, x, result.golden)
        print(f"wrote {path}")
