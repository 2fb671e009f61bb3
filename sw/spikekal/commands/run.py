"""``spikekal run SCENARIO``: Spike-Kal on the machine, checked bit for bit
(``spikekal.api.run_on_machine``): the accuracy (the machine's fixed point beside the
float Spike-Kal, the KF/EKF and the oracle) and the cost tables. A mismatch names the
first divergence and exits 1."""
from __future__ import annotations

import json

from spikekal.commands.options import add_data_arguments, add_lanes_argument, scenario_from
from spikekal.engines.simulate import ENGINES
from spikekal.errors import UserError

HELP = ("run Spike-Kal as firmware on the ISS or the RTL and check it bit for bit against the "
        "golden model")
# The files ``run --out DIR`` writes (with --plot also PLOT_FILE), and how each is opened.
OUT_FILES = {"run.json": "w", "steps.csv": "w", "steps.npz": "wb"}
PLOT_FILE = "run-trajectories.png"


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
    from spikekal.files import Outputs

    if args.plot and args.out is None:
        raise UserError("--plot needs --out DIR (the figures are written there)")
    with Outputs(inputs=[args.obs] if args.obs is not None else []) as outputs:
        files = _plan(outputs, args.out, args.plot) if args.out is not None else None
        if args.plot:
            from spikekal.analysis import plots
            plots.pyplot()
        scenario, what = scenario_from(args)
        say = StageLines(f"run {what}")
        result = run_on_machine(scenario, engine=args.engine, lanes=args.lanes,
                                steps=args.steps, no_nfu=args.no_nfu, trace=args.trace,
                                progress=say)
        say.done()
        result.accuracy = accuracy_table(result)
        print(report(result, what, args.no_nfu), flush=True)
        if files is not None:
            _write(files, result, args)
    if files is not None:
        print(f"wrote {', '.join(o.path for o in files.values())}")
    return 0 if result.equal else 1


def _plan(outputs, folder: str, plot: bool) -> dict:
    """The outputs of ``--out DIR``, checked before the run (``spikekal.files``): the
    folder takes new files, and none of them is a directory, read-only or an input."""
    import os

    from spikekal.files import check_folder

    check_folder("--out", folder)
    names = dict(OUT_FILES, **({PLOT_FILE: "wb"} if plot else {}))
    return {name: outputs.add("--out", os.path.join(folder, name), mode)
            for name, mode in names.items()}


def report(result, what: str, no_nfu: bool) -> str:
    """The tables ``spikekal run`` prints."""
    from spikekal.api import clock

    g, costs = result.golden, result.costs
    tool = f" ({result.tool})" if result.tool else ""
    lines = [f"== Spike-Kal on the machine: {what}, {g.layout.steps} steps, engine "
             f"{result.engine}{tool}, LANES {result.lanes}"
             f"{', network in software' if no_nfu else ''} =="]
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
        lines += [f"{name:34s}" + "".join(f"{v:12.4g}" if abs(v) >= 1e6 else f"{v:12.4f}"
                                          for v in mse)
                  for name, mse in result.accuracy.items()]
        lines += [f"({note})" for note in result.notes]
    lines += ["", "Cost (cycles from the engine's counters):"]
    for name, phase in costs.phases.items():
        lines.append(f"  {name:16s} {phase.instructions_per_step:9.0f} instructions/step "
                     f"{phase.cycles_per_step:9.0f} cycles/step  ({phase.steps} steps)")
    lines.append(f"  CPI {costs.cpi:.2f}, NFU {100 * costs.nfu_share:.1f} % of the cycles, "
                 f"code {costs.code_bytes} bytes, data {costs.data_bytes} bytes")
    lines += clock.step_lines({name: phase.cycles_per_step
                              for name, phase in costs.phases.items()},
                             clock.design_of(no_nfu, result.variant), result.lanes)
    if costs.energy:
        lines.append("  energy (45 nm activity model, docs/energy.md; counted on the ISS): "
                     + ", ".join(f"{name} {e.nj_per_step:.1f} nJ/step (NFU "
                                 f"{e.nfu_nj_per_step:.1f})"
                                 for name, e in costs.energy.items()))
    if g.saturations:
        lines.append("  saturations: "
                     + ", ".join(f"{q} {n}" for q, n in sorted(g.saturations.items())))
    return "\n".join(lines)


def _write(files: dict, result, args) -> None:
    """run.json (the run's settings and summary), steps.csv and steps.npz (per step x
    and K of the machine), and the figure when asked for, into their planned outputs."""
    import io

    import numpy as np

    from spikekal.models.fixedpoint.golden import decode

    x, K, _ = decode(result.words, result.golden.layout, result.config)
    scenario = result.scenario
    files["run.json"].file.write(json.dumps(result.summary(args.scenario, args.obs), indent=2,
                                            default=str) + "\n")
    n, m = scenario.n, scenario.m
    names = ([f"x_{s}" for s in scenario.state_names]
             + [f"K_{i}_{j}" for i in range(n) for j in range(m)])
    table = np.hstack([x, K.reshape(len(K), -1)])
    files["steps.csv"].file.write("step," + ",".join(names) + "\n" + "".join(
        f"{t}," + ",".join(f"{v:.9g}" for v in row) + "\n" for t, row in enumerate(table)))
    buffer = io.BytesIO()
    np.savez(buffer, x=x, K=K, words=np.asarray(result.words, dtype=np.uint32))
    files["steps.npz"].file.write(buffer.getvalue())
    if PLOT_FILE in files:
        from spikekal.analysis import plots
        plots.machine_figure(files[PLOT_FILE].file, scenario, x, result.golden)
