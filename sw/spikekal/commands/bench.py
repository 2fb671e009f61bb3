"""``spikekal bench TARGET``: speed figures printed by a command, not by timed tests.

``iss``, ``nfu``, ``pysim`` and ``verilator`` measure simulation speed, printed as
min / median / max over repetitions; ``run`` measures the firmware's cycles per filter
step (``spikekal.api.bench_costs``; ``--model FILE``: of a model file's run) and the wall
time of a full linear run; ``scaling`` Spike-Kal's and the KF's costs and accuracy on
coupled chains of growing size (``spikekal.api.scaling_study``).
"""
from __future__ import annotations

import platform
import statistics

from spikekal.errors import UserError
from spikekal.measurement import Measurement

HELP = ("measure simulation speed of a target (iss, nfu, pysim, verilator: min/median/max "
        "over repetitions), the firmware's cycles per filter step (run) or Spike-Kal's "
        "cost against the KF's on coupled chains of growing size (scaling)")

TARGETS = ("iss", "nfu", "pysim", "run", "scaling", "verilator")
# The options only some targets read (option -> those targets): given to another target,
# an error, not ignored.
ONLY_FOR = {"insns": ("iss",), "build": ("verilator",), "out": ("run", "scaling"),
            "model": ("run",), "sizes": ("scaling",), "plot": ("scaling",)}
DEFAULT_INSNS = 1_000_000


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=TARGETS, help="what to measure")
    parser.add_argument("--repeat", type=int, default=5, help="repetitions (default 5)")
    parser.add_argument("--insns", type=int,
                        help="iss only: instructions per ALU-loop repetition, roughly (default "
                             f"{DEFAULT_INSNS}); the NFU loop runs a tenth of that")
    parser.add_argument("--build", action="store_true",
                        help="verilator only: also time a build of each model from nothing")
    parser.add_argument("--out", metavar="FILE.json",
                        help="run and scaling: also write the figures as JSON (checked before "
                             "the work)")
    parser.add_argument("--model", metavar="FILE.toml",
                        help="run only: the costs of a model file's run (docs/models.md) "
                             "instead of the built-in scenarios'")
    parser.add_argument("--sizes", metavar="N,N,...",
                        help="scaling only: the chain sizes (even n in 2-16; default all)")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="scaling only: also draw the cycles over n (needs matplotlib)")


def measure(args, out=None) -> list[Measurement]:
    """The target's figures (``run`` and ``scaling`` print their tables and write them as
    JSON into the open file ``out`` on the way)."""
    from spikekal import api

    if args.target == "iss":
        return api.bench_iss(args.repeat, DEFAULT_INSNS if args.insns is None else args.insns)
    if args.target == "nfu":
        return api.bench_nfu(args.repeat)
    if args.target == "pysim":
        return api.bench_pysim(args.repeat)
    if args.target == "verilator":
        return api.bench_verilator(args.repeat, args.build)
    if args.target == "scaling":
        return bench_scaling(out, args.sizes, args.plot)
    return bench_run(args.repeat, out, args.model)


def bench_run(repeat: int, out=None, model: str | None = None) -> list[Measurement]:
    """``spikekal bench run``: the cost tables, then the full-run wall time as samples (not
    for a model file: its tables only); the figures as JSON into the open file ``out``
    when given."""
    import json

    from spikekal import api

    def say(text: str) -> None:
        print(f"bench run: {text}", flush=True)

    if model is not None:
        figures = api.bench_costs(scenarios=(), models=[api.load_model(model)], progress=say)
        times = None
    else:
        figures = api.bench_costs(progress=say)
        times = api.full_run_seconds(repeat)
    print(report(figures))
    if out is not None:
        data = figures.to_json()
        if times is not None:
            data["full_linear_run_seconds"] = times
        out.write(json.dumps(data, indent=2) + "\n")
    return [] if times is None else [Measurement("spikekal run linear (3000 steps, ISS)", "s",
                                                 times)]


def bench_scaling(out, sizes: str | None, plot: str | None) -> list[Measurement]:
    """``spikekal bench scaling``: the chain family's cost and accuracy tables; the figures
    as JSON into the open file ``out`` when given."""
    import json

    from spikekal import api
    from spikekal.models.chain import SIZES

    chosen = SIZES
    if sizes is not None:
        try:
            chosen = tuple(int(v) for v in sizes.split(","))
        except ValueError:
            raise UserError(f"--sizes {sizes!r}: expected even sizes such as 2,4,8") from None
        bad = [v for v in chosen if v not in SIZES]
        if bad or not chosen:
            raise UserError(f"--sizes {sizes}: each must be one of "
                            f"{', '.join(map(str, SIZES))}")
    if plot is not None:
        from spikekal.analysis import plots
        plots.pyplot()              # fails now, not after the runs, without matplotlib
    study = api.scaling_study(chosen, progress=lambda text: print(f"bench scaling: {text}",
                                                                   flush=True))
    print(scaling_report(study))
    if out is not None:
        out.write(json.dumps(study.to_json(), indent=2) + "\n")
    if plot is not None:
        from spikekal.analysis import plots
        plots.scaling_figure(study, plot)
        print(f"wrote {plot}")
    return []


def report(figures) -> str:
    """The tables of ``spikekal bench run`` (a ``BenchCosts``)."""
    from spikekal.api import clock

    lanes = list(next(iter(figures.scenarios.values())).lanes)
    lines = [f"cycles per filter step after the teacher phase (mean of {figures.after_steps} "
             "steps, seed 0; the ISS's timing model, equal to the RTL's)", ""]
    head = (f"{'scenario':<10}" + "".join(f"{'L' + str(k):>8}" for k in lanes)
            + f"{'no NFU':>9}{'KF/EKF':>9}{'vs KF':>7}{'dearest':>9}{'KF/EKF':>8}")
    lines += [head]
    for name, row in figures.scenarios.items():
        one, kf = row.lanes[1], row.kf
        lines.append(f"{name:<10}" + "".join(f"{row.lanes[k].cycles:8.0f}" for k in lanes)
                     + f"{row.no_nfu.cycles:9.0f}{kf.cycles:9.0f}"
                     f"{one.cycles / kf.cycles:6.2f}x{one.worst:9.0f}{kf.worst:8.0f}")
    lines += ["", "dearest: the most cycles of any one of those steps (LANES 1), beside the "
              "KF/EKF's"]
    lines += ["", "the step's parts (cycles), LANES 1: network = coding, ticks, decoder reads "
              "on the NFU; adaptation = the teacher-free prediction-error method", "",
              f"{'scenario':<10}{'network':>9}{'no NFU':>9}{'NFU gain':>10}{'adaptation':>12}"
              f"{'rest':>7}"]
    for name, row in figures.scenarios.items():
        one, soft = row.lanes[1], row.no_nfu
        rest = one.cycles - one.network - one.adaptation
        lines.append(f"{name:<10}{one.network:9.0f}{soft.network:9.0f}"
                     f"{soft.network / one.network:9.1f}x{one.adaptation:12.0f}{rest:7.0f}")
    lines += clock.bench_lines(figures)
    lines += ["", "energy per filter step after the teacher phase (nJ; the 45 nm activity model "
              "of docs/energy.md, LANES 1)", "",
              f"{'scenario':<10}{'Spike-Kal':>10}{'its NFU':>9}{'no NFU':>9}{'KF/EKF':>9}"
              f"{'vs KF':>7}"]
    for name, row in figures.scenarios.items():
        one, soft, kf = row.lanes[1], row.no_nfu, row.kf
        lines.append(f"{name:<10}{one.nj:10.1f}{one.nfu_nj:9.1f}{soft.nj:9.1f}"
                     f"{kf.nj:9.1f}{one.nj / kf.nj:6.2f}x")
    return "\n".join(lines)


def scaling_report(study) -> str:
    """The tables of ``spikekal bench scaling`` (a ``Scaling``)."""
    gates = study.gates
    names = {"seen": "Spike-Kal (seen within one step)", "all": "Spike-Kal (every gain)"}
    lines = [f"scaling: a chain of n/2 masses observed at its ends (spikekal.models.chain); "
             f"cycles per step after the teacher phase (mean of {study.after_steps} steps, "
             "and the dearest), LANES 1, the ISS's timing model; MACs and divisions per "
             "step counted from the algorithm", ""]
    head = f"{'n':>3}{'m':>3}{'KF':>9}{'dearest':>9}{'MACs':>8}{'div':>5}"
    for gate in gates:
        head += f" |{'adapted':>8}{names[gate][:9]:>10}{'dearest':>9}{'MACs':>8}{'div':>6}" \
                f"{'vs KF':>7}"
    lines.append(head)
    for p in study.points:
        row = (f"{p.n:3d}{p.m:3d}{p.kf.cycles:9.0f}{p.kf.worst:9.0f}{p.kf_macs:8.0f}"
               f"{p.kf_divisions:5.0f}")
        for gate in gates:
            s = p.spikekal[gate]
            row += (f" |{s.adapted:8d}{s.cost.cycles:10.0f}{s.cost.worst:9.0f}{s.macs:8.0f}"
                    f"{s.divisions:6.2f}{s.cost.cycles / p.kf.cycles:6.2f}x")
        lines.append(row)
    lines += ["", "gates: " + "; ".join(f"{g} = {names[g]}" for g in gates), "",
              "Spike-Kal's step in parts (cycles, the mean step): network = coding, ticks, "
              "decoder reads on the NFU; adaptation = the teacher-free prediction-error "
              "method; rest = the prediction, the innovation, the gain applied, the host "
              "trace's words", ""]
    head = f"{'n':>3}"
    for gate in gates:
        head += f" |{gate + ': network':>16}{'adaptation':>12}{'rest':>7}"
    lines.append(head)
    for p in study.points:
        row = f"{p.n:3d}"
        for gate in gates:
            c = p.spikekal[gate].cost
            rest = c.cycles - c.network - c.adaptation
            row += f" |{c.network:16.0f}{c.adaptation:12.0f}{rest:7.0f}"
        lines.append(row)
    lines += ["",
              f"MSE over the oracle KF's (fixed-point Spike-Kal, last quarter of {study.steps} "
              f"steps, seeds 0-{study.seeds - 1}): positions / every state / worst state", ""]
    head = f"{'n':>3}{'KF (mismatched)':>24}"
    for gate in gates:
        head += f"{names[gate]:>36}"
    lines.append(head)
    for p in study.points:
        cells = [p.kf_accuracy] + [p.spikekal[g].accuracy for g in gates]
        widths = [24] + [36] * len(gates)
        lines.append(f"{p.n:3d}" + "".join(
            f"{f'{a.positions:.3f} / {a.states:.3f} / {a.worst:.3f}':>{w}}"
            for a, w in zip(cells, widths, strict=True)))
    lines += ["", "log-log slopes over n >= 4 (cost ~ n^slope):"]
    lines += [f"  {name:34s} {value:5.2f}" for name, value in study.slopes().items()]
    for gate in gates:
        n = study.crossover(gate)
        lines.append(f"  {names[gate]} below the KF from n = {n} on" if n is not None
                     else f"  {names[gate]} is not below the KF at the largest size")
    return "\n".join(lines)


def _figure(value: float) -> str:
    return f"{value:,.0f}" if value >= 100 else f"{value:.2f}"


def _machine_line() -> str:
    import os

    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
            f"Python {platform.python_version()}, load average "
            + " ".join(f"{x:.2f}" for x in os.getloadavg()))


def run_command(args) -> int:
    from spikekal.files import Outputs

    for option, targets in ONLY_FOR.items():
        if getattr(args, option) not in (None, False) and args.target not in targets:
            raise UserError(f"--{option} goes with bench {' or '.join(targets)} only "
                            f"(bench {args.target} does not read it)")
    if args.repeat < 1:
        raise UserError(f"--repeat {args.repeat}: must be at least 1")
    if args.insns is not None and args.insns < 1000:
        raise UserError(f"--insns {args.insns}: must be at least 1000")
    with Outputs() as outputs:   # --out is checked now, not after minutes of work
        out = outputs.add("--out", args.out, "w") if args.out is not None else None
        results = measure(args, out.file if out is not None else None)
    if out is not None:
        print(f"wrote {args.out}")
    repeated = f"{args.repeat} repetitions; " if results else ""
    print(f"spikekal bench {args.target}: {repeated}{_machine_line()}")
    for name, unit, samples in results:
        print(f"  {name:<28} min {_figure(min(samples)):>12}  median "
              f"{_figure(statistics.median(samples)):>12}  max {_figure(max(samples)):>12}  {unit}")
    return 0
