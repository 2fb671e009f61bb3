"""``spikekal bench TARGET``: speed figures printed by a command, not by timed tests.

``TARGETS`` maps a target name to ``"module:function"``; the function takes the parsed
arguments and returns a list of (workload name, unit, samples) which are printed as
min / median / max. Other engines add their target to ``TARGETS``.
"""
from __future__ import annotations

import importlib
import platform
import statistics

from spikekal.errors import UserError

HELP = ("measure simulation speed of a target (iss, nfu, pysim, verilator: min/median/max "
        "over repetitions) or the firmware's cycles per filter step (run)")

TARGETS = {"iss": "spikekal.iss.bench:bench_iss", "nfu": "spikekal.bench:bench_nfu",
           "pysim": "spikekal.hw.pysim_bench:bench_pysim",
           "verilator": "spikekal.hw.verilator.bench:bench_verilator",
           "run": "spikekal.cycles:bench_run"}
# The options only some targets read (option -> those targets): given to another target,
# an error, not ignored.
ONLY_FOR = {"insns": ("iss",), "build": ("verilator",), "out": ("run",)}
DEFAULT_INSNS = 1_000_000


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=sorted(TARGETS), help="what to measure")
    parser.add_argument("--repeat", type=int, default=5, help="repetitions (default 5)")
    parser.add_argument("--insns", type=int,
                        help="iss only: instructions per ALU-loop repetition, roughly (default "
                             f"{DEFAULT_INSNS}); the NFU loop runs a tenth of that")
    parser.add_argument("--build", action="store_true",
                        help="verilator only: also time a build of each model from nothing")
    parser.add_argument("--out", metavar="FILE.json",
                        help="run only: also write the figures as JSON (checked before the "
                             "work)")


def bench_nfu(args):
    """Microseconds per golden NFU operation (``spikekal.nfu.bench``), one sample per
    repetition, so the spread shows next to the ISS figures."""
    from spikekal.nfu.bench import measure

    runs = [measure(1) for _ in range(args.repeat)]
    return [(name, "us/op", [run[k][1] for run in runs]) for k, (name, _) in enumerate(runs[0])]


def _figure(value: float) -> str:
    return f"{value:,.0f}" if value >= 100 else f"{value:.2f}"


def _machine_line() -> str:
    import os

    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
            f"Python {platform.python_version()}, load average "
            + " ".join(f"{x:.2f}" for x in os.getloadavg()))


def run(args) -> int:
    from spikekal.files import Outputs

    for option, targets in ONLY_FOR.items():
        if getattr(args, option) not in (None, False) and args.target not in targets:
            raise UserError(f"--{option} goes with bench {' or '.join(targets)} only "
                            f"(bench {args.target} does not read it)")
    if args.repeat < 1:
        raise UserError(f"--repeat {args.repeat}: must be at least 1")
    args.insns = DEFAULT_INSNS if args.insns is None else args.insns
    if args.insns < 1000:
        raise UserError(f"--insns {args.insns}: must be at least 1000")
    module_name, function = TARGETS[args.target].split(":")
    with Outputs() as outputs:   # --out is checked now, not after minutes of work
        out = outputs.add("--out", args.out, "w") if args.out is not None else None
        args.json = out.file if out is not None else None   # the target writes its figures
        results = getattr(importlib.import_module(module_name), function)(args)
    if out is not None:
        print(f"wrote {args.out}")
    print(f"spikekal bench {args.target}: {args.repeat} repetitions; {_machine_line()}")
    for name, unit, samples in results:
        print(f"  {name:<28} min {_figure(min(samples)):>12}  median "
              f"{_figure(statistics.median(samples)):>12}  max {_figure(max(samples)):>12}  {unit}")
    return 0
