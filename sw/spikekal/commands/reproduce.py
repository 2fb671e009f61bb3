"""``spikekal reproduce``: every method on the paper's scenarios (or a model file's seeded
runs, ``--model FILE``) over N seeds, the paper's tables (``spikekal.api.reproduce``).

Writes ``DIR/<scenario>.json`` (a model's: ``DIR/<name>.json``) and, with ``--plot``,
figures in the shape of the paper's Figs 3-5; with ``--sweep`` the mismatch-factor sweep
instead (``DIR/<scenario>-sweep.json``). Nothing else is written.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from spikekal.errors import UserError
from spikekal.files import results_folder, write_file
from spikekal.models.scenarios import BASE_NAMES

HELP = "reproduce the paper's tables (every method, N seeds) and write DIR/<scenario>.json"


def add_arguments(parser) -> None:
    parser.add_argument("scenario", nargs="?", choices=BASE_NAMES + ("all",),
                        help="scenario to run (or --model FILE)")
    parser.add_argument("--model", metavar="FILE.toml",
                        help="a model file (docs/models.md): its seeded runs instead of a "
                             "scenario")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (default 10)")
    parser.add_argument("--out", default="results", help="output directory (default results/)")
    parser.add_argument("--plot", action="store_true",
                        help="also write PNG figures (needs matplotlib)")
    parser.add_argument("--sweep", action="store_true",
                        help="run the mismatch-factor sweep instead of the main table")
    parser.add_argument("--noise-step", action="store_true",
                        help="use the variant whose noise changes mid-run (<scenario>-step)")
    parser.add_argument("--steps", type=int,
                        help="steps per run (default: the scenario's, as in the paper)")
    parser.add_argument("--q", type=float,
                        help="true process-noise level (overrides the scenario's)")
    parser.add_argument("--r", type=float,
                        help="true observation-noise std (overrides the scenario's)")
    parser.add_argument("--q-mismatch", type=float, help="filters' Q = this x true Q")
    parser.add_argument("--r-mismatch", type=float, help="filters' R = this x true R")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes of a local Dask cluster (default 2; 1: in this "
                             "process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the seeds on the Dask cluster at this scheduler "
                             "(tcp://HOST:PORT) instead")


def run_command(args) -> int:
    from spikekal.api import load_model
    from spikekal.api.tables import SWEEP, reproduce_each, scenario_names, scenario_options
    from spikekal.commands.progress import RunCounter

    if (args.scenario is None) == (args.model is None):
        raise UserError("give a scenario (linear, lorenz, uav, all) or --model FILE")
    model = load_model(args.model) if args.model else None
    names = [model.name] if model else scenario_names(args.scenario, args.noise_step)
    scenario_options(args.steps, args.q, args.r, args.q_mismatch, args.r_mismatch)
    if args.plot and args.sweep:
        raise UserError("--plot goes with the main table: the sweep (--sweep) draws no "
                        "figures")
    if args.plot:
        from spikekal.analysis import plots
        plots.pyplot()                # fails now, not after the runs, without matplotlib
    out = Path(args.out)
    settings = len(SWEEP) if args.sweep else 1
    progress = RunCounter("reproduce", len(names) * settings * max(args.seeds, 1))
    with results_folder("--out", args.out):            # checked before the runs
        for result in reproduce_each(args.scenario or "all", model=model, seeds=args.seeds,
                                     sweep=args.sweep, noise_step=args.noise_step,
                                     steps=args.steps, q=args.q, r=args.r,
                                     q_mismatch=args.q_mismatch, r_mismatch=args.r_mismatch,
                                     jobs=args.jobs, scheduler=args.scheduler,
                                     traces=args.plot, on_run=progress.step,
                                     on_scenario=progress.part_done):
            _report(result, args, out)
    progress.done()
    return 0


def _report(result, args, out: Path) -> None:
    """Print one scenario's tables and write its files."""
    from spikekal.api.tables import format_sweep, format_tables, sweep_json, table_json

    for warning in result.warnings:
        print(f"spikekal reproduce: warning: {warning}", file=sys.stderr)
    if args.sweep:
        print(format_sweep(result), flush=True)
        _write_json(out / f"{result.name}-sweep.json", sweep_json(result))
        return
    table = result.tables[0]
    print(format_tables(result.name, result.seeds, table), flush=True)
    _write_json(out / f"{result.name}.json", table_json(result.name, result.seeds, table))
    if args.plot:
        from spikekal.analysis import plots
        assert result.traces is not None, "traces were asked for"
        for path in plots.write_figures(out, result.name, result.traces):
            print(f"wrote {path}")


def _write_json(path: Path, data: dict) -> None:
    write_file(path, json.dumps(data, indent=2, allow_nan=False) + "\n", "--out")
    print(f"wrote {path}")
