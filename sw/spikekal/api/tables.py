"""Every method on the paper's scenarios over N seeds: the tables of ``spikekal reproduce``
(the paper's Tables I-III in its shape, with the oracle, the baselines and the ablations)
and the mismatch-factor sweep. Seeds run as tasks of ``api.cluster``: in this process,
or on a local or remote Dask cluster, the path ``spikekal explore`` takes.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spikekal.api.cluster import open_runner, run_all
from spikekal.errors import UserError
from spikekal.models.scenarios import BASE_NAMES, STEP_SUFFIX
from spikekal.numerals import LARGEST, SMALLEST, in_range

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
# The rows Spike-Kal's per-seed wins are counted against: what the network and the
# adaptation each add, and the affine rival the network must beat.
WINS_AGAINST = ("Spike-Kal (decoder only)", "Spike-Kal (teacher only)",
                "Spike-Kal (one-multiply)")




@dataclass
class MethodFigures:
    """One method's figures over the seeds, per reported state: the mean and population
    std over seeds of the whole-run MSE and MAE, after the burn-in and in the last
    quarter; its neurons; the seconds its slowest state takes to get within 10 % of its
    own final level and to 1.1 x the first (KF/EKF) row's final level."""

    neurons: int | None
    mse: np.ndarray
    mse_std: np.ndarray
    mae: np.ndarray
    mae_std: np.ndarray
    mse_after: np.ndarray
    mse_after_std: np.ndarray
    mae_after: np.ndarray
    mae_after_std: np.ndarray
    mse_final: np.ndarray
    mse_final_std: np.ndarray
    convergence_s: float
    to_kf_level_s: float


@dataclass
class Table:
    """One scenario and setting over the seeds: every method in table order, the cost per
    observed step of the Kalman row and Spike-Kal (``spikekal.analysis.opcount``), and for
    each row of ``WINS_AGAINST`` that was run, per state on how many seeds Spike-Kal is
    below it."""

    states: tuple[str, ...]
    dt: float
    methods: dict[str, MethodFigures]
    costs: dict[str, dict]
    wins: dict[str, list[int]]


@dataclass
class ScenarioTables:
    """A scenario's tables: one per setting (the main table, or each mismatch setting of
    the sweep), and with ``traces`` seed 0's estimates, gains and network shares."""

    name: str
    seeds: int
    settings: list[dict]
    tables: list[Table]
    traces: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)   # rows left out, and why


@dataclass
class Reproduction:
    """``reproduce``'s result: each scenario's tables, in the order they ran."""

    scenarios: dict[str, ScenarioTables] = field(default_factory=dict)


def reproduce(scenario: str = "all", **options) -> Reproduction:
    """Every method on ``scenario`` (a name, or ``all``; or ``model=`` a ModelFile) over
    seeds; the options are ``reproduce_each``'s."""
    result = Reproduction()
    for tables in reproduce_each(scenario, **options):
        result.scenarios[tables.name] = tables
    return result


def reproduce_each(scenario: str = "all", *, model=None, seeds: int = 10, sweep: bool = False,
                   noise_step: bool = False, steps: int | None = None, q: float | None = None,
                   r: float | None = None, q_mismatch: float | None = None,
                   r_mismatch: float | None = None, jobs: int = 2,
                   scheduler: str | None = None, traces: bool = False,
                   on_run: Callable[[str], None] | None = None,
                   on_scenario: Callable[[str, float], None] | None = None
                   ) -> Iterator[ScenarioTables]:
    """Each scenario's tables as soon as its runs are done: ``scenario`` (``linear``,
    ``lorenz``, ``uav`` or ``all``; ``noise_step``: the variants whose noise changes mid-run),
    or ``model`` (a ModelFile: its seeded runs), over ``seeds`` seeds (0..N-1), the main
    table or with ``sweep`` the mismatch sweep; ``steps``, ``q``, ``r``, ``q_mismatch``,
    ``r_mismatch`` change the scenarios' own; ``jobs`` worker processes of a local Dask
    cluster (1: in this process), or the Dask cluster at ``scheduler`` (``api.cluster``);
    ``traces`` keeps seed 0's traces for the figures. ``on_run(what)`` hears each run
    done, ``on_scenario(name, seconds)`` each scenario."""
    names = ([model.name + (STEP_SUFFIX if noise_step else "")] if model is not None
             else scenario_names(scenario, noise_step))
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise UserError(f"--seeds must be at least 1, got {seeds}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise UserError(f"--jobs must be at least 1, got {jobs}")
    base = scenario_options(steps, q, r, q_mismatch, r_mismatch)
    if model is not None and noise_step:
        base["noise_step"] = True
    for name in names:          # validates the options before any work
        _scenario(name, model, 0, dict(base, steps=10))
    settings = ([dict(base, q_mismatch=qm, r_mismatch=rm) for qm, rm in SWEEP]
                if sweep else [base])
    workers = None if scheduler is not None else jobs
    with open_runner(workers, scheduler, flag="--jobs") as runner:
        for name in names:  # one scenario at a time, so its tables come as soon as they are done
            tasks = [(name, model, i, setting, seed, traces and seed == 0 and not sweep, sweep)
                     for i, setting in enumerate(settings) for seed in range(seeds)]
            started = time.monotonic()
            results = {}
            for task, result in run_all(runner, run_seed, tasks):
                _, _, setting, _, seed, *_ = task
                if not result.ok:
                    what = f"{name} seed {seed}"
                    if result.user_error:
                        raise UserError(f"{what}: {result.error}")
                    raise RuntimeError(f"{what} failed: {result.error}")
                key, value = result.value
                results[key] = value
                if on_run is not None:
                    on_run(f"{name} seed {seed}{f' setting {setting}' if setting else ''}")
            if on_scenario is not None:
                on_scenario(name, time.monotonic() - started)
            yield ScenarioTables(name, seeds, settings,
                                 [_collect(results, name, i, seeds) for i in range(len(settings))],
                                 results[(name, 0, 0)]["traces"] if traces and not sweep else None,
                                 _left_out(name, results))


def _left_out(name: str, results: dict) -> list[str]:
    """A row some run could not have (past the fixed point's formats), once per row: it
    is left out of the tables."""
    left_out: dict[str, tuple[int, str]] = {}
    for result in results.values():
        for method, reason in result["skipped"].items():
            left_out[method] = (left_out.get(method, (0, ""))[0] + 1, reason)
    return [f"{name}: row {method} left out ({count} of {len(results)} runs): {reason}"
            for method, (count, reason) in left_out.items()]


def scenario_names(scenario: str, noise_step: bool = False) -> list[str]:
    """The scenarios ``scenario`` names (``all``: every one), the noise-step variants with
    ``noise_step``."""
    if scenario != "all" and scenario not in BASE_NAMES:
        raise UserError(f"unknown scenario {scenario!r}; choose one of "
                        f"{', '.join(BASE_NAMES + ('all',))}")
    return [s + (STEP_SUFFIX if noise_step else "")
            for s in (BASE_NAMES if scenario == "all" else (scenario,))]


def scenario_options(steps, q, r, q_mismatch, r_mismatch) -> dict:
    """The scenario options of reproduce's arguments, each checked with its flag's name."""
    options = {}
    for flag, key, value in (("--q", "q", q), ("--r", "r", r)):
        if value is not None:
            if not math.isfinite(value) or value < 0:
                raise UserError(f"{flag} must be a finite noise level >= 0, got {value}")
            if not in_range(value, zero=True):
                raise UserError(f"{flag} {value:g}: must be 0 or between {SMALLEST:g} and "
                                f"{LARGEST:g} (the filters square it and some square that)")
            options[key] = value
    for flag, key, value in (("--q-mismatch", "q_mismatch", q_mismatch),
                             ("--r-mismatch", "r_mismatch", r_mismatch)):
        if value is not None:
            if not math.isfinite(value) or value <= 0:
                raise UserError(f"{flag} must be a finite factor > 0, got {value}")
            if not in_range(value):
                raise UserError(f"{flag} {value:g}: must be between {SMALLEST:g} and "
                                f"{LARGEST:g}")
            options[key] = value
    if steps is not None:
        if steps < 2:
            raise UserError(f"--steps must be at least 2, got {steps}")
        options["steps"] = steps
    return options


def _scenario(name: str, model, seed: int, options: dict):
    """Scenario ``name`` for ``seed``, or the seeded run of ``model`` (a ModelFile)."""
    if model is None:
        from spikekal.models.scenarios import make

        return make(name, seed, **options)
    from spikekal.models.scenarios.simulation import simulate

    scenario = simulate(model, seed, **options)
    scenario.name, scenario.seed = name, seed
    return scenario


def run_seed(task) -> tuple:
    """Run every method on one (scenario or model, setting, seed); picklable for the
    process pool."""
    from spikekal.analysis import metrics
    from spikekal.models.filters.base import run_filter
    from spikekal.models.methods import methods_for

    name, model, setting_index, options, seed, keep_traces, sweep = task
    scenario = _scenario(name, model, seed, options)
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


def method_costs(scenario) -> dict:
    """Operations per observed step of the Kalman row and of Spike-Kal
    (``spikekal.analysis.opcount``)."""
    from spikekal.analysis.opcount import step_costs
    from spikekal.models.config import config_for

    return step_costs(scenario, config_for(scenario))


def _wins(per_seed: list, method: str = "Spike-Kal") -> dict[str, list[int]]:
    """For each row of WINS_AGAINST run on every seed (as ``method``): per reported
    state, on how many seeds ``method``'s MSE is below that row's."""
    return {against: [int(v) for v in sum(r["rows"][method]["summary"]["mse"]
                                          < r["rows"][against]["summary"]["mse"]
                                          for r in per_seed)]
            for against in WINS_AGAINST
            if all(method in r["rows"] and against in r["rows"] for r in per_seed)}


def _collect(results: dict, name: str, setting: int, seeds: int) -> Table:
    """Per method over seeds: mean/std figures, convergence time and neurons; the cost
    per step and the per-seed wins of Spike-Kal over its ablations."""
    from spikekal.analysis import metrics

    per_seed = [results[(name, setting, s)] for s in range(seeds)]
    meta = per_seed[0]["meta"]
    methods = [m for m in per_seed[0]["rows"] if all(m in r["rows"] for r in per_seed)]
    table = Table(tuple(meta["states"]), meta["dt"], {}, meta["costs"], _wins(per_seed))
    reference_level = None      # the first row's (KF/EKF) final level, per state
    for method in methods:
        row = per_seed[0]["rows"][method]
        with np.errstate(all="ignore"):    # a diverged method: inf and nan figures
            figures = metrics.over_seeds([r["rows"][method]["summary"] for r in per_seed])
            mean_sq = np.mean([r["rows"][method]["sq_errors"] for r in per_seed], axis=0)
            if reference_level is None:
                reference_level = mean_sq[len(mean_sq) // 2:].mean(axis=0)
            table.methods[method] = MethodFigures(
                neurons=row["neurons"], **figures,
                convergence_s=_seconds(metrics.convergence_steps(mean_sq), meta["dt"]),
                to_kf_level_s=_seconds(metrics.steps_to_level(mean_sq, reference_level),
                                       meta["dt"]))
    return table


def _seconds(steps: np.ndarray, dt: float) -> float:
    """The slowest state's step count in seconds; infinite if a state never gets there."""
    return float(steps.max() * dt) if (steps >= 0).all() else math.inf


def _number(value: float) -> float | None:
    """A finite float for JSON; a diverged (non-finite) figure becomes null."""
    return float(value) if math.isfinite(value) else None


def table_json(name: str, seeds: int, table: Table) -> dict:
    """The schema: scenario, seeds, methods -> neurons, mse, mae, mse_std per state;
    cost_per_step -> method -> macs, divisions, nfu; wins -> one entry per ablation of
    ``WINS_AGAINST`` that was run: Spike-Kal's per-state count of seeds below it."""
    states = table.states
    return {"scenario": name, "seeds": seeds, "methods": {
        method: {"neurons": row.neurons,
                 "mse": {s: _number(v) for s, v in zip(states, row.mse, strict=True)},
                 "mae": {s: _number(v) for s, v in zip(states, row.mae, strict=True)},
                 "mse_std": {s: _number(v) for s, v in zip(states, row.mse_std, strict=True)}}
        for method, row in table.methods.items()},
        "cost_per_step": table.costs,
        "wins": [{"method": "Spike-Kal", "against": against,
                  "seeds_below": dict(zip(states, counts, strict=True))}
                 for against, counts in table.wins.items()]}


def sweep_json(result: ScenarioTables) -> dict:
    """One entry per mismatch setting, each a table in ``table_json``'s schema."""
    name, seeds = result.name, result.seeds
    return {"scenario": name, "seeds": seeds, "settings": [
        {"q_mismatch": setting["q_mismatch"], "r_mismatch": setting["r_mismatch"],
         "methods": table_json(name, seeds, table)["methods"]}
        for setting, table in zip(result.settings, result.tables, strict=True)]}


def _fmt(value: float, digits: int = 3, missing: str = "diverged") -> str:
    """A figure of the tables: fixed point, or three significant digits past a million."""
    if not math.isfinite(value):
        return missing
    return f"{value:.{digits}f}" if abs(value) < 1e6 else f"{value:.3g}"


def format_tables(name: str, seeds: int, table: Table) -> str:
    """The paper's table shape (Method, Neurons, per-state MSE) with ours, MAE and the paper's."""
    base = name.removesuffix("-step")
    paper = PAPER.get(base, {}) if base == name else {}
    states = table.states
    kf = next(iter(table.methods))
    lines = [f"== {name}: {seeds} seeds; mean (std) over seeds; [paper] =="]
    for title, key in (("MSE, whole run", "mse"), ("MAE, whole run", "mae"),
                       ("MSE after convergence (burn-in excluded)", "mse_after"),
                       ("MSE, last quarter of the run", "mse_final")):
        body = []
        for method, row in table.methods.items():
            cells = []
            for i in range(len(states)):
                cell = _fmt(getattr(row, key)[i]) + (f" ({_fmt(row.mse_std[i], 2)})"
                                                     if key == "mse" else "")
                if key == "mse" and method in paper:
                    cell += f" [{paper[method][1][i]:.2f}]"
                cells.append(cell)
            body.append((method, "-" if row.neurons is None else str(row.neurons), cells))
        width = 2 + max(len(c) for _, _, cells in body for c in cells + list(states))
        lines += ["", title,
                  f"{'Method':28s}{'Neurons':>8s}" + "".join(f"{s:>{width}s}" for s in states)]
        lines += [f"{method:28s}{neurons:>8s}" + "".join(f"{c:>{width}s}" for c in cells)
                  for method, neurons, cells in body]
    if table.wins:
        lines.append("")
    lines += [f"Spike-Kal below {against}, seeds of {seeds}: "
              + ", ".join(f"{s} {w}" for s, w in zip(states, counts, strict=True))
              for against, counts in table.wins.items()]
    lines += ["", "Cost per observed step (multiply-accumulates, divisions, NFU instructions; "
              "structural zeros and ones skipped: docs/spikekal.md):"]
    lines += [f"{method:28s}{c['macs']:>8.4g} MAC{c['divisions']:>4g} div{c['nfu']:>5d} NFU"
              for method, c in table.costs.items()]
    lines += ["", f"Convergence, s (slowest state), and as a ratio to the {kf} row:",
              f"{'':28s}{'within 10 % of own final level':>30s}"
              f"{'at 1.1 x ' + kf + ' final level':>30s}"]
    ref = table.methods[kf]
    for method, row in table.methods.items():
        cells = []
        for key in ("convergence_s", "to_kf_level_s"):
            value, base = getattr(row, key), getattr(ref, key)
            ratio = value / base if base > 0 else math.nan
            cells.append(f"{_fmt(value, 2, 'never'):>20s} x{_fmt(ratio, 2, '-'):<9s}")
        lines.append((f"{method:28s}" + "".join(cells)).rstrip())
    return "\n".join(lines) + "\n"


def format_sweep(result: ScenarioTables) -> str:
    """Per mismatch setting, each method's per-state MSE (whole run)."""
    states = result.tables[0].states
    lines = [f"== {result.name}: mismatch sweep (filters' Q, R = factor x true); "
             f"MSE {'/'.join(states)} =="]
    for setting, table in zip(result.settings, result.tables, strict=True):
        lines.append(f"q x{setting['q_mismatch']:g}, r x{setting['r_mismatch']:g}")
        for method, row in table.methods.items():
            lines.append(f"    {method:28s}" + " / ".join(_fmt(v) for v in row.mse))
    return "\n".join(lines) + "\n"
