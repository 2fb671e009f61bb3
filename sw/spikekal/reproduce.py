"""``spikekal reproduce``: every method on the paper's scenarios over N seeds, the paper's tables.

Writes ``DIR/<scenario>.json`` (schema: issue 2) and, with ``--plot``, figures in the
shape of the paper's Figs 3-5; with ``--sweep`` the mismatch-factor sweep instead
(``DIR/<scenario>-sweep.json``). Seeds run in a process pool. Nothing else is written.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from spikekal.errors import UserError
from spikekal.files import results_folder, write_file
from spikekal.numerals import LARGEST, SMALLEST, in_range

HELP = "reproduce the paper's tables (every method, N seeds) and write DIR/<scenario>.json"

SCENARIOS = ("linear", "lorenz", "uav")

# The paper's Tables I-III: method -> (neurons, MSE per reported state).
PAPER: dict[str, dict[str, tuple[int | None, tuple[float, ...]]]] = {
    "linear": {"KF": (None, (0.19, 0.21, 1.46, 2.05)),
               "SNN Kalman": (28, (0.50, 0.56, 1.49, 2.00)),
               "Spike-Kal": (14, (0.16, 0.17, 1.47, 2.01))},
    "lorenz": {"EKF": (None, (0.20, 1.11, 0.73)),
               "SNN Kalman": (14, (5.01, 5.79, 3.94)),
               "Spike-Kal": (7, (0.16, 0.48, 0.60))},
    "uav": {"KF": (None, (8.67, 4.64)),
            "SNN Kalman": (28, (10.15, 5.00)),
            "Spike-Kal": (14, (8.10, 3.24))},
}

# Mismatch sweep: (q_mismatch, r_mismatch); the filters' Q, R = factor x the true ones.
SWEEP = ((1.0, 1.0), (0.3, 3.0), (0.1, 1.0), (1.0, 10.0), (0.1, 10.0),
         (3.0, 0.3), (10.0, 1.0), (1.0, 0.1))
# SNN Kalman ignores Q and R, the ablations are not the question of the sweep, and the
# fixed-point row is the float Spike-Kal's to within its tolerance (fixed-point.md).
SWEEP_SKIP = ("SNN Kalman", "Spike-Kal (fixed point)")


def add_arguments(parser) -> None:
    parser.add_argument("scenario", choices=SCENARIOS + ("all",), help="scenario to run")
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
                        help="worker processes (default 2)")


def run(args) -> int:
    options = _options(args)
    if args.seeds < 1:
        raise UserError(f"--seeds must be at least 1, got {args.seeds}")
    if args.jobs < 1:
        raise UserError(f"--jobs must be at least 1, got {args.jobs}")
    out = Path(args.out)
    names = [s + ("-step" if args.noise_step else "") for s in
             (SCENARIOS if args.scenario == "all" else (args.scenario,))]
    from spikekal.scenarios import make
    for name in names:
        make(name, 0, **dict(options, steps=10))       # validates the options before any work
    if args.plot and args.sweep:
        raise UserError("--plot goes with the main table: the sweep (--sweep) draws no "
                        "figures")
    if args.plot:
        from spikekal import plots
        plots.pyplot()                # fails now, not after the runs, without matplotlib

    settings = ([dict(options, q_mismatch=q, r_mismatch=r) for q, r in SWEEP]
                if args.sweep else [options])
    progress = _Progress(len(names) * len(settings) * args.seeds)
    with results_folder("--out", args.out), _Mapper(args.jobs) as mapper:  # checked before the runs
        for name in names:  # one scenario at a time, so its output comes as soon as it is done
            tasks = [(name, i, setting, seed, args.plot and seed == 0 and not args.sweep,
                      args.sweep)
                     for i, setting in enumerate(settings) for seed in range(args.seeds)]
            started = time.monotonic()
            results = {}
            for key, value in mapper(run_seed, tasks):
                results[key] = value
                progress.step(key)
            progress.scenario_done(name, time.monotonic() - started)
            _report(name, args, settings, results, out)
    progress.done()
    return 0


def _report(name: str, args, settings: list, results: dict, out: Path) -> None:
    """Print one scenario's tables and write its files (a row left out on some seed is
    left out of the tables, with a warning saying why)."""
    left_out: dict[str, tuple[int, str]] = {}
    for result in results.values():
        for method, reason in result["skipped"].items():
            left_out[method] = (left_out.get(method, (0, ""))[0] + 1, reason)
    for method, (count, reason) in left_out.items():
        print(f"spikekal reproduce: warning: {name}: row {method} left out ({count} of "
              f"{len(results)} runs): {reason}", file=sys.stderr)
    if args.sweep:
        sweep = [(setting, _collect(results, name, i, args.seeds))
                 for i, setting in enumerate(settings)]
        print(format_sweep(name, sweep), flush=True)
        _write_json(out / f"{name}-sweep.json", sweep_json(name, args.seeds, sweep))
        return
    table = _collect(results, name, 0, args.seeds)
    print(format_tables(name, args.seeds, table), flush=True)
    _write_json(out / f"{name}.json", table_json(name, args.seeds, table))
    if args.plot:
        from spikekal import plots
        for path in plots.write_figures(out, name, results[(name, 0, 0)]["traces"]):
            print(f"wrote {path}")


def _options(args) -> dict:
    """Scenario options from the command line, each checked with its flag's name."""
    options = {}
    for flag, key, low in (("--q", "q", 0.0), ("--r", "r", 0.0)):
        value = getattr(args, key)
        if value is not None:
            if not math.isfinite(value) or value < low:
                raise UserError(f"{flag} must be a finite noise level >= 0, got {value}")
            if not in_range(value, zero=True):
                raise UserError(f"{flag} {value:g}: must be 0 or between {SMALLEST:g} and "
                                f"{LARGEST:g} (the filters square it and some square that)")
            options[key] = value
    for flag, key in (("--q-mismatch", "q_mismatch"), ("--r-mismatch", "r_mismatch")):
        value = getattr(args, key)
        if value is not None:
            if not math.isfinite(value) or value <= 0:
                raise UserError(f"{flag} must be a finite factor > 0, got {value}")
            if not in_range(value):
                raise UserError(f"{flag} {value:g}: must be between {SMALLEST:g} and "
                                f"{LARGEST:g}")
            options[key] = value
    if args.steps is not None:
        if args.steps < 2:
            raise UserError(f"--steps must be at least 2, got {args.steps}")
        options["steps"] = args.steps
    return options


# ---- running -----------------------------------------------------------------------------

def run_seed(task) -> tuple:
    """Run every method on one (scenario, setting, seed); picklable for the process pool."""
    from spikekal import metrics
    from spikekal.filters.base import run as run_filter
    from spikekal.methods import methods_for
    from spikekal.scenarios import make

    name, setting_index, options, seed, keep_traces, sweep = task
    scenario = make(name, seed, **options)
    rows, skipped = {}, {}
    traces: dict[str, Any] | None = (
        {"scenario": scenario, "estimates": {}, "gains": {}, "shares": {}} if keep_traces else None)
    for method, factory in methods_for(scenario, ablations=not sweep).items():
        if sweep and method in SWEEP_SKIP:
            continue
        try:
            filt = factory(scenario)
        except UserError as exc:    # a row this scenario cannot have (past the fixed point)
            skipped[method] = str(exc)
            continue
        with np.errstate(all="ignore"):   # a diverging method's figures are inf: "diverged"
            estimates, gains, shares = run_filter(filt, scenario, shares=True)
        assert scenario.truth is not None, "the paper's scenarios are simulated"
        with np.errstate(all="ignore"):
            errors = metrics.run_errors(estimates, scenario.truth, scenario.reported)
            rows[method] = {"neurons": filt.neurons,
                            "summary": metrics.run_summary(errors, scenario.burn_in),
                            "sq_errors": (errors ** 2).astype(np.float32)}
        if traces is not None:
            traces["estimates"][method] = estimates
            traces["gains"][method] = gains
            traces["shares"][method] = shares
    meta = {"states": scenario.reported_names, "dt": scenario.dt, "costs": method_costs(scenario)}
    return (name, setting_index, seed), {"rows": rows, "meta": meta, "traces": traces,
                                         "skipped": skipped}


class _Mapper:
    """``map`` over a process pool of ``jobs`` workers (plain ``map`` when jobs is 1)."""

    def __init__(self, jobs: int):
        self.pool = (ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_interrupts)
                     if jobs > 1 else None)

    def __enter__(self):
        return self.pool.map if self.pool else map

    def __exit__(self, *exc) -> None:
        if self.pool:
            self.pool.shutdown(cancel_futures=True)


def _ignore_interrupts() -> None:
    """In a worker: Ctrl-C, SIGTERM and SIGHUP are the parent's to handle (one message,
    its status, the outputs cleaned up), not each worker's traceback."""
    import signal

    from spikekal.files import STOP_SIGNALS

    for name in STOP_SIGNALS:
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)


class _Progress:
    """One status line on stderr: runs done, the last one, elapsed time."""

    def __init__(self, total: int):
        self.total, self.start, self.count = total, time.monotonic(), 0
        self.tty = sys.stderr.isatty()

    def _print(self, line: str, final: bool = False) -> None:
        if self.tty:
            print("\r" + line + ("\n" if final else ""), end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def step(self, key) -> None:
        self.count += 1
        name, setting, seed = key
        self._print(f"reproduce: {self.count}/{self.total} runs ({name} seed {seed}"
                    f"{f' setting {setting}' if setting else ''}), "
                    f"{time.monotonic() - self.start:.0f} s")

    def scenario_done(self, name: str, seconds: float) -> None:
        self._print(f"reproduce: {name} done in {seconds:.1f} s", final=True)

    def done(self) -> None:
        print(f"reproduce: {self.total} runs in {time.monotonic() - self.start:.1f} s",
              file=sys.stderr)


def method_costs(scenario) -> dict:
    """Operations per observed step of the Kalman row and of Spike-Kal (spikekal.cost)."""
    from spikekal.cost import step_costs
    from spikekal.filters.spikekal import config_for

    return step_costs(scenario, config_for(scenario))


def _wins(per_seed: list, method: str, against: str) -> list[int] | None:
    """Per reported state, on how many seeds ``method``'s MSE is below ``against``'s."""
    if not all(method in r["rows"] and against in r["rows"] for r in per_seed):
        return None
    return [int(v) for v in sum(r["rows"][method]["summary"]["mse"]
                                < r["rows"][against]["summary"]["mse"]
                                for r in per_seed)]


def _collect(results: dict, name: str, setting: int, seeds: int) -> dict:
    """Per method over seeds: mean/std figures, convergence time and neurons; the cost
    per step and the per-seed wins of Spike-Kal over its decoder-only ablation."""
    from spikekal import metrics

    per_seed = [results[(name, setting, s)] for s in range(seeds)]
    meta = per_seed[0]["meta"]
    methods = [m for m in per_seed[0]["rows"] if all(m in r["rows"] for r in per_seed)]
    table = {"states": meta["states"], "dt": meta["dt"], "methods": {}, "costs": meta["costs"],
             "wins": _wins(per_seed, "Spike-Kal", "Spike-Kal (decoder only)")}
    reference_level = None      # the first row's (KF/EKF) final level, per state
    for method in methods:
        row = per_seed[0]["rows"][method]
        with np.errstate(all="ignore"):    # a diverged method: inf and nan figures
            figures = metrics.over_seeds([r["rows"][method]["summary"] for r in per_seed])
            mean_sq = np.mean([r["rows"][method]["sq_errors"] for r in per_seed], axis=0)
            if reference_level is None:
                reference_level = mean_sq[len(mean_sq) // 2:].mean(axis=0)
            table["methods"][method] = dict(
                figures, neurons=row["neurons"],
                convergence_s=_seconds(metrics.convergence_steps(mean_sq), meta["dt"]),
                to_kf_level_s=_seconds(metrics.steps_to_level(mean_sq, reference_level),
                                       meta["dt"]))
    return table


def _seconds(steps: np.ndarray, dt: float) -> float:
    """The slowest state's step count in seconds; infinite if a state never gets there."""
    return float(steps.max() * dt) if (steps >= 0).all() else math.inf


# ---- output ------------------------------------------------------------------------------

def _number(value: float) -> float | None:
    """A finite float for JSON; a diverged (non-finite) figure becomes null."""
    return float(value) if math.isfinite(value) else None


def table_json(name: str, seeds: int, table: dict) -> dict:
    """The schema: scenario, seeds, methods -> neurons, mse, mae, mse_std per state;
    cost_per_step -> method -> macs, divisions, nfu; wins -> Spike-Kal's per-state count
    of seeds below its decoder-only ablation (null when that row is not run)."""
    states = table["states"]
    wins = table.get("wins")
    return {"scenario": name, "seeds": seeds, "methods": {
        method: {"neurons": row["neurons"],
                 "mse": {s: _number(v) for s, v in zip(states, row["mse"], strict=True)},
                 "mae": {s: _number(v) for s, v in zip(states, row["mae"], strict=True)},
                 "mse_std": {s: _number(v) for s, v in zip(states, row["mse_std"], strict=True)}}
        for method, row in table["methods"].items()},
        "cost_per_step": table["costs"],
        "wins": None if wins is None else {"method": "Spike-Kal",
                                           "against": "Spike-Kal (decoder only)",
                                           "seeds_below": dict(zip(states, wins, strict=True))}}


def sweep_json(name: str, seeds: int, sweep: list) -> dict:
    """One entry per mismatch setting, each a table in the issue's schema."""
    return {"scenario": name, "seeds": seeds, "settings": [
        {"q_mismatch": setting["q_mismatch"], "r_mismatch": setting["r_mismatch"],
         "methods": table_json(name, seeds, table)["methods"]} for setting, table in sweep]}


def _write_json(path: Path, data: dict) -> None:
    write_file(path, json.dumps(data, indent=2, allow_nan=False) + "\n", "--out")
    print(f"wrote {path}")


def _fmt(value: float, digits: int = 3, missing: str = "diverged") -> str:
    """A figure of the tables: fixed point, or three significant digits past a million."""
    if not math.isfinite(value):
        return missing
    return f"{value:.{digits}f}" if abs(value) < 1e6 else f"{value:.3g}"


def format_tables(name: str, seeds: int, table: dict) -> str:
    """The paper's table shape (Method, Neurons, per-state MSE) with ours, MAE and the paper's."""
    base = name.removesuffix("-step")
    paper = PAPER.get(base, {}) if base == name else {}
    states = table["states"]
    kf = next(iter(table["methods"]))
    lines = [f"== {name}: {seeds} seeds; mean (std) over seeds; [paper] =="]
    for title, key in (("MSE, whole run", "mse"), ("MAE, whole run", "mae"),
                       ("MSE after convergence (burn-in excluded)", "mse_after"),
                       ("MSE, last quarter of the run", "mse_final")):
        body = []
        for method, row in table["methods"].items():
            cells = []
            for i in range(len(states)):
                cell = _fmt(row[key][i]) + (f" ({_fmt(row[key + '_std'][i], 2)})" if key == "mse"
                                            else "")
                if key == "mse" and method in paper:
                    cell += f" [{paper[method][1][i]:.2f}]"
                cells.append(cell)
            body.append((method, "-" if row["neurons"] is None else str(row["neurons"]), cells))
        width = 2 + max(len(c) for _, _, cells in body for c in cells + list(states))
        lines += ["", title,
                  f"{'Method':28s}{'Neurons':>8s}" + "".join(f"{s:>{width}s}" for s in states)]
        lines += [f"{method:28s}{neurons:>8s}" + "".join(f"{c:>{width}s}" for c in cells)
                  for method, neurons, cells in body]
    if table.get("wins") is not None:
        lines += ["", f"Spike-Kal below Spike-Kal (decoder only), seeds of {seeds}: "
                  + ", ".join(f"{s} {w}" for s, w in zip(states, table["wins"], strict=True))]
    lines += ["", "Cost per observed step (multiply-accumulates, divisions, NFU instructions; "
              "structural zeros and ones skipped: docs/spikekal.md):"]
    lines += [f"{method:28s}{c['macs']:>8.4g} MAC{c['divisions']:>4d} div{c['nfu']:>5d} NFU"
              for method, c in table["costs"].items()]
    lines += ["", f"Convergence, s (slowest state), and as a ratio to the {kf} row:",
              f"{'':28s}{'within 10 % of own final level':>30s}"
              f"{'at 1.1 x ' + kf + ' final level':>30s}"]
    ref = table["methods"][kf]
    for method, row in table["methods"].items():
        cells = []
        for key in ("convergence_s", "to_kf_level_s"):
            ratio = row[key] / ref[key] if ref[key] > 0 else math.nan
            cells.append(f"{_fmt(row[key], 2, 'never'):>20s} x{_fmt(ratio, 2, '-'):<9s}")
        lines.append((f"{method:28s}" + "".join(cells)).rstrip())
    return "\n".join(lines) + "\n"


def format_sweep(name: str, sweep: list) -> str:
    """Per mismatch setting, each method's per-state MSE (whole run)."""
    states = sweep[0][1]["states"]
    lines = [f"== {name}: mismatch sweep (filters' Q, R = factor x true); "
             f"MSE {'/'.join(states)} =="]
    for setting, table in sweep:
        lines.append(f"q x{setting['q_mismatch']:g}, r x{setting['r_mismatch']:g}")
        for method, row in table["methods"].items():
            lines.append(f"    {method:28s}" + " / ".join(_fmt(v) for v in row["mse"]))
    return "\n".join(lines) + "\n"
