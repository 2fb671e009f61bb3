"""``spikekal explore SPACE.toml``: every design point of a space measured for accuracy,
cycles, area, clock and energy, on this machine or a Dask cluster
(``spikekal.api.exploration``; the space file's format is in docs/exploration.md).

Writes ``OUT/points.parquet`` and ``OUT/points.csv`` (the table, after every point),
``OUT/space.toml`` (the space it measured) and ``OUT/front-<scenario>.png``; prints the
fronts. Progress goes to stderr.
"""
from __future__ import annotations

from pathlib import Path

HELP = ("explore a design space (SPACE.toml): accuracy, cycles, area, clock and energy of "
        "every point, the Pareto fronts, on this machine or a Dask cluster")


def add_arguments(parser) -> None:
    parser.add_argument("space", metavar="SPACE.toml", help="the design space (TOML)")
    parser.add_argument("--out", metavar="DIR",
                        help="output folder (default: results/<space file's name>)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster at this scheduler (tcp://HOST:PORT)")
    parser.add_argument("--workers", type=int,
                        help="local worker processes (default: one per core; 1: in this "
                             "process)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the points OUT holds from this code version, measure the "
                             "rest")
    parser.add_argument("--no-plot", action="store_true", help="write no figures")
    parser.add_argument("--compare", metavar="GRID.parquet",
                        help="after a search: how much of this grid table's front it found")


def run_command(args) -> int:
    from spikekal import api
    from spikekal.api.exploration import check_output, require_table_libraries
    from spikekal.api.space import SEARCHES, read_space
    from spikekal.commands.progress import PointBar

    require_table_libraries()
    space = read_space(args.space)
    out = Path(args.out) if args.out else Path("results") / space.name
    check_output(out, args.resume)
    grid = api.read_table(args.compare) if args.compare else None
    if not args.no_plot:
        from spikekal.analysis.front_plots import pyplot
        pyplot()                # fails now, not after the sweep, without matplotlib
    bar = PointBar("explore")
    search = space.search
    how = (f"a grid of {space.size} points" if search.method == "grid" else
           f"{SEARCHES[search.method]}, {search.trials} evaluations of {space.size} points")
    print(f"explore: {how} x {len(space.scenarios)} scenarios, {len(space.seeds)} seeds; "
          f"writing to {out}/", flush=True)
    result = api.explore(space, out=out, scheduler=args.scheduler, workers=args.workers,
                         resume=args.resume, plots=not args.no_plot, progress=bar)
    bar.done()
    print(report(result))
    if grid is not None:
        print(comparison(api.compare_fronts(result.table, grid)))
    for path in sorted(result.files):
        print(f"wrote {path}")
    return 0


def report(result) -> str:
    """Each scenario's front (its knobs and measures), then the run's figures."""
    table = result.table
    lines = []
    for scenario, objectives in result.objectives.items():
        front = table[(table["scenario"] == scenario) & table["pareto"]]
        lines += ["", f"{scenario}: {len(front)} points on the front of "
                  f"{', '.join(objectives)}"]
        for _, row in front.sort_values(list(objectives)).iterrows():
            cells = [f"{name} {_fmt(row[name])}" for name in objectives]
            lines.append(f"  {row['point']:<40s} " + ", ".join(cells))
    failed = table[table["status"] != "ok"] if len(table) else table
    for _, row in failed.iterrows():
        lines.append(f"failed: {row['scenario']} {row['point']}: {row['error']}")
    kinds = ", ".join(f"{k} {v:.0f} s" for k, v in sorted(result.task_seconds.items()))
    lines += ["", f"{len(table)} rows: {result.measured} measured now, {result.resumed} "
              f"resumed, {result.failed} failed"
              + (f", {result.dropped} of another code version dropped" if result.dropped
                 else ""),
              f"{result.tasks} tasks ({kinds or 'none'}) on {result.workers} worker(s) "
              f"({result.address}) in {result.seconds:.0f} s; code {result.code_version}"]
    return "\n".join(lines).lstrip("\n")


def comparison(fronts) -> str:
    """What a search found of a grid's front, per scenario."""
    lines = [""]
    for c in fronts.values():
        lines.append(f"{c.scenario}: {c.evaluations} evaluations of {c.grid_points} grid points "
                     f"found {c.found} of the grid front's {c.grid_front} ({c.coverage:.0%}); "
                     f"hypervolume {c.hypervolume:.1%} of the grid front's "
                     f"({', '.join(c.objectives)})")
    return "\n".join(lines)


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
