"""``spikekal bench TARGET``: speed figures printed by a command, not by timed tests.

``iss``, ``nfu``, ``pysim`` and ``verilator`` measure simulation speed, printed as
min / median / max over repetitions; ``run`` measures the firmware's cycles per filter
step (``spikekal.api.bench_costs``) and the wall time of a full linear run.
"""
from __future__ import annotations

import platform
import statistics

from spikekal.errors import UserError
from spikekal.measurement import Measurement

HELP = ("measure simulation speed of a target (iss, nfu, pysim, verilator: min/median/max "
        "over repetitions) or the firmware's cycles per filter step (run)")

TARGETS = ("iss", "nfu", "pysim", "run", "verilator")
# The options only some targets read (option -> those targets): given to another target,
# an error, not ignored.
ONLY_FOR = {"insns": ("iss",), "build": ("verilator",), "out": ("run",)}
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
                        help="run only: also write the figures as JSON (checked before the "
                             "work)")


def measure(args, out=None) -> list[Measurement]:
    """The target's figures (``run`` prints its tables and writes them as JSON into the
    open file ``out`` on the way)."""
    from spikekal import api

    if args.target == "iss":
        return api.bench_iss(args.repeat, DEFAULT_INSNS if args.insns is None else args.insns)
    if args.target == "nfu":
        return api.bench_nfu(args.repeat)
    if args.target == "pysim":
        return api.bench_pysim(args.repeat)
    if args.target == "verilator":
        return api.bench_verilator(args.repeat, args.build)
    return bench_run(args.repeat, out)


def bench_run(repeat: int, out=None) -> list[Measurement]:
    """``spikekal bench run``: the cost tables, then the full-run wall time as samples; the
    figures as JSON into the open file ``out`` when given."""
    import json

    from spikekal import api

    figures = api.bench_costs(progress=lambda text: print(f"bench run: {text}", flush=True))
    times = api.full_run_seconds(repeat)
    print(report(figures))
    if out is not None:
        data = figures.to_json()
        data["full_linear_run_seconds"] = times
        out.write(json.dumps(data, indent=2) + "\n")
    return [Measurement("spikekal run linear (3000 steps, ISS)", "s", times)]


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
    lines += ["", "scaling: linear (constant velocity) in 1-3 axes, LANES 1", "",
              f"{'axes':<6}{'n':>3}{'m':>3}{'Spike-Kal':>11}{'KF':>8}{'ratio':>8}"
              f"{'without adaptation':>20}"]
    for scale in figures.scaling:
        sk, kf = scale.spikekal, scale.kf
        lines.append(f"{scale.axes:<6}{scale.n:3d}{scale.m:3d}{sk.cycles:11.0f}"
                     f"{kf.cycles:8.0f}{sk.cycles / kf.cycles:7.2f}x"
                     f"{sk.cycles - sk.adaptation:20.0f}")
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
    print(f"spikekal bench {args.target}: {args.repeat} repetitions; {_machine_line()}")
    for name, unit, samples in results:
        print(f"  {name:<28} min {_figure(min(samples)):>12}  median "
              f"{_figure(statistics.median(samples)):>12}  max {_figure(max(samples)):>12}  {unit}")
    return 0
