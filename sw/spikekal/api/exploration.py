"""The co-design loop: every design point of a space measured for accuracy, cycles,
area, clock and energy together, in one tidy table (docs/exploration.md).

``explore(space)`` turns each (point, scenario) into the tasks of ``api.measure`` (the
golden model per seed, the references per seed, the cost on the ISS, the hardware
figures of the point's NFU), runs them on ``api.cluster`` (this process, a local Dask
cluster or an existing one), and makes a row of the table as soon as the row's tasks
are done. A task shared by several rows (the same NFU, the same accuracy at another
LANES) runs once. A failing task fails its rows, with the reason, and no other.

With ``out`` the table is written after every row (``points.parquet`` and
``points.csv``, each whole or absent), so an interrupted sweep loses only the rows in
flight; ``resume`` keeps the rows already there that were measured by this code
version (the key is the row's point, scenario and measurement settings, and the code
version) and measures the rest. At the end the Pareto front is marked per scenario and
the fronts are plotted.
"""
from __future__ import annotations

import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spikekal.api import measure
from spikekal.api.cluster import Runner, TaskResult, open_runner
from spikekal.api.space import Space, machine_nfu, read_space, reported_names
from spikekal.errors import UserError

TABLE = "points"                 # OUT/points.parquet, OUT/points.csv
SPACE_COPY = "space.toml"        # the space file of the last run into OUT
META_KEY = b"spikekal"           # the Parquet schema metadata the run records
COST_FIELDS = {"cycles": "cycles", "worst": "cycles_worst", "instructions": "instructions",
               "network": "network_cycles", "adaptation": "adaptation_cycles", "nj": "nj",
               "nfu_nj": "nfu_nj"}
HARDWARE_FIELDS = ("luts", "ffs", "dsps", "brams", "fmax_mhz", "fmax_low_mhz")
CELL_COUNTS = ("luts", "ffs", "dsps")  # whole numbers in points.csv, also beside a failed row


@dataclass(frozen=True)
class Progress:
    """Where a sweep is: rows done (resumed ones included) and failed of ``total``,
    seconds so far and the estimate of the seconds left (None before the first row)."""

    done: int
    failed: int
    total: int
    resumed: int
    elapsed: float
    left: float | None
    last: str = ""


@dataclass
class Exploration:
    """``explore``'s result: the table (a pandas DataFrame, a row per point and scenario),
    the objectives of each scenario's front, the files written, how many rows were
    measured now, kept from the output, dropped (another code version) and failed, the
    wall seconds, the seconds per task kind run now, the workers and where they ran."""

    space: Space
    table: Any
    objectives: dict[str, tuple[str, ...]]
    files: list[Path] = field(default_factory=list)
    measured: int = 0
    resumed: int = 0
    dropped: int = 0
    failed: int = 0
    seconds: float = 0.0
    task_seconds: dict[str, float] = field(default_factory=dict)
    tasks: int = 0
    workers: int = 1
    address: str = "in process"
    code_version: str = ""

    @property
    def front(self):
        """The rows on their scenario's Pareto front."""
        return self.table[self.table["pareto"]]


def explore(space: Space | str | Path, *, out: str | Path | None = None,
            scheduler: str | None = None, workers: int | None = None, resume: bool = False,
            plots: bool = True, hardware: Callable | None = None,
            progress: Callable[[Progress], None] | None = None) -> Exploration:
    """Measure every point of ``space`` (a ``Space`` or a TOML file) on its scenarios.

    ``out``: the folder of the table, the space file and the plots (nothing written
    without it); ``resume``: keep the rows ``out`` holds from this code version;
    ``workers`` local Dask workers (None: one per core; 1: in this process) or the Dask
    cluster at ``scheduler``; ``plots``: write the fronts' figures (needs matplotlib);
    ``hardware(nfu, settings)``: a stand-in for ``analysis.hardware``'s
    ``hardware_figures``; ``progress(Progress)`` after every row."""
    from spikekal.files import write_file

    require_table_libraries()
    space = space if isinstance(space, Space) else read_space(space)
    code = measure.code_version()
    kept: dict[str, dict] = {}
    dropped = 0
    if out is not None:
        table_path = check_output(out, resume)
        if table_path.exists():
            kept, dropped = _resumable(table_path, code)
        write_file(Path(out) / SPACE_COPY, space.text, "--out")
    if plots and out is not None:
        from spikekal.analysis.front_plots import pyplot
        pyplot()                             # fails now, not after the sweep, without it
    started = time.monotonic()
    result = Exploration(space, None, {}, dropped=dropped, code_version=code)
    with open_runner(workers, scheduler) as runner:
        result.workers, result.address = runner.workers, runner.address
        sweep = Sweep(space, runner, code, hardware, kept, out, progress, started)
        sweep.expected = len(space.scenarios) * (space.size if space.search.method == "grid"
                                                 else min(space.size, space.search.trials))
        if space.search.method == "grid":
            for point in space.grid():
                for scenario in space.scenarios:
                    sweep.add(point, scenario, "grid")
            while sweep.busy:
                sweep.wait()
        else:
            from spikekal.api.search import search

            search(space, sweep)
        sweep.write(final=True)
    result.table, result.objectives = sweep.table()
    result.files = list(sweep.files)
    if plots and out is not None:
        from spikekal.analysis.front_plots import write_front_plots

        result.files += write_front_plots(Path(out), result.table, result.objectives)
    result.measured, result.resumed = sweep.measured, sweep.resumed
    result.failed = int((result.table["status"] != "ok").sum()) if len(result.table) else 0
    result.seconds = time.monotonic() - started
    result.task_seconds, result.tasks = sweep.task_seconds, sweep.tasks_run
    return result


def require_table_libraries() -> None:
    """pandas and pyarrow (the table, Parquet), or a UserError saying how to get them."""
    import importlib.util

    missing = [m for m in ("pandas", "pyarrow") if importlib.util.find_spec(m) is None]
    if missing:
        raise UserError(f"explore needs {' and '.join(missing)}: pip install "
                        "'spikekal[explore]'")


def check_output(out, resume: bool) -> Path:
    """Before any work: ``out`` is a folder that takes new files, and holds no table
    unless ``resume`` continues it; the table's path."""
    from spikekal.files import check_folder

    check_folder("--out", out)
    path = Path(out) / f"{TABLE}.parquet"
    if path.exists() and not resume:
        raise UserError(f"--out {out}: holds a table ({path.name}) already; --resume to "
                        "continue it, or choose another folder")
    return path


def row_key(space: Space, point: dict, scenario: str) -> str:
    """What identifies a row across runs: the scenario, the point, the settings it was
    measured with (the code version is a column of its own)."""
    return (f"{scenario} | {measure.knobs_text(tuple(point.items()))} | seeds="
            f"{','.join(map(str, space.seeds))} steps={space.steps} after={space.after} "
            f"hardware={space.hardware.label}")


def _resumable(path: Path, code: str) -> tuple[dict[str, dict], int]:
    """The rows of the table at ``path`` that this code measured and that succeeded, by
    key, and how many rows of other code versions are dropped."""
    table = read_table(path)
    keep = (table["code_version"] == code) & (table["status"] == "ok")
    rows = table[keep].to_dict("records")
    return {r["key"]: r for r in rows}, int((table["code_version"] != code).sum())


def read_table(path) -> Any:
    """A table ``explore`` wrote (``points.parquet``), as a pandas DataFrame; its run's
    metadata (code version, space file, objectives) in ``DataFrame.attrs``."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a table of spikekal explore: {exc}") from None
    frame = table.to_pandas()
    meta = (table.schema.metadata or {}).get(META_KEY)
    frame.attrs = json.loads(meta) if meta else {}
    return frame


@dataclass
class _Plan:
    """A row to measure: its point, scenario, origin and the keys of its jobs by kind."""

    point: dict[str, Any]
    scenario: str
    origin: str
    trial: int | None
    jobs: dict[str, list]
    order: int


class Sweep:
    """The rows of one run: ``add`` a (point, scenario), ``wait`` for the next task and
    get the rows it completed; each completed row is in the table at once."""

    def __init__(self, space: Space, runner: Runner, code: str, hardware: Callable | None,
                 kept: dict[str, dict], out, progress, started: float):
        self.space, self.runner, self.code, self.provider = space, runner, code, hardware
        self.rows: dict[str, dict] = dict(kept)         # key -> row, resumed ones included
        self.order: dict[str, int] = {}
        self.plans: dict[str, _Plan] = {}
        self.results: dict[str, TaskResult] = {}
        self.waiting: dict[str, list[str]] = {}         # task key -> row keys that need it
        self.out, self.progress, self.started = out, progress, started
        self.files: set[Path] = set()
        self.measured = self.tasks_run = 0
        self.resumed_keys: set[str] = set()
        self.task_seconds: dict[str, float] = {}
        self.total = 0                                  # rows planned
        self.expected = 0                               # rows the run will plan in all

    @property
    def resumed(self) -> int:
        return len(self.resumed_keys)

    @property
    def busy(self) -> bool:
        return bool(self.plans)

    def add(self, point: dict[str, Any], scenario: str, origin: str,
            trial: int | None = None) -> str:
        """Plan the row of ``point`` on ``scenario`` (nothing if it is planned or done);
        its key."""
        key = row_key(self.space, point, scenario)
        if key in self.plans or key in self.order:
            return key
        self.order[key] = len(self.order)
        self.total += 1
        if key in self.rows:                         # measured by this code before
            self.resumed_keys.add(key)
            self._report(key)
            return key
        plan = _Plan(dict(point), scenario, origin, trial, self._jobs(point, scenario),
                     self.order[key])
        self.plans[key] = plan
        for job in (j for jobs in plan.jobs.values() for j in jobs):
            if job.key not in self.results:
                self.waiting.setdefault(job.key, []).append(key)
                self.runner.submit(job.key, measure.run, job)
        if self._ready(plan):
            self._complete(key)
        return key

    def row(self, key: str) -> dict | None:
        return self.rows.get(key)

    def wait(self) -> list[str]:
        """Wait for the next task; the keys of the rows it completed."""
        task, result = self.runner.next_done()
        self.results[task] = result
        self.tasks_run += 1
        kind = task.split(" ", 1)[0]
        self.task_seconds[kind] = self.task_seconds.get(kind, 0.0) + result.seconds
        done = []
        for key in self.waiting.pop(task, []):
            plan = self.plans.get(key)
            if plan is not None and self._ready(plan):
                self._complete(key)
                done.append(key)
        return done

    def _jobs(self, point: dict, scenario: str) -> dict[str, list]:
        s, code = self.space, self.code
        knobs = tuple(point.items())
        network = tuple((k, v) for k, v in knobs if k != "lanes")
        jobs: dict[str, list] = {
            "references": [measure.ReferenceJob(scenario, seed, s.steps, code)
                           for seed in s.seeds],
            "accuracy": [measure.AccuracyJob(scenario, seed, s.steps, network, code)
                         for seed in s.seeds],
            "cost": [measure.CostJob(scenario, s.seeds[0], knobs, s.after, code)],
            "hardware": []}
        if s.hardware.measure != "none":
            try:
                nfu = machine_nfu(scenario, point)
            except UserError:
                nfu = None       # no such unit: the point's program fails to build, saying why
            if nfu is not None:
                jobs["hardware"].append(measure.HardwareJob(nfu, s.hardware, code,
                                                            self.provider))
        return jobs

    def _ready(self, plan: _Plan) -> bool:
        return all(j.key in self.results for jobs in plan.jobs.values() for j in jobs)

    def _complete(self, key: str) -> None:
        plan = self.plans.pop(key)
        self.rows[key] = make_row(self.space, plan, self.results, key, self.code)
        self.measured += 1
        self.write()
        self._report(key)

    def _report(self, key: str) -> None:
        if self.progress is None:
            return
        failed = sum(r["status"] != "ok" for k, r in self.rows.items() if k in self.order)
        done = len(self.order) - len(self.plans)
        total = max(self.total, self.expected)
        elapsed = time.monotonic() - self.started
        left = (elapsed / self.measured * (total - done)) if self.measured else None
        self.progress(Progress(done, failed, total, self.resumed, elapsed, left,
                               key.split(" | seeds")[0]))

    def table(self):
        """The rows as a DataFrame in plan order (resumed rows not planned now last),
        each scenario's front marked; the objectives per scenario."""
        import pandas as pd

        from spikekal.analysis.pareto import mark_fronts

        rows = sorted(self.rows.values(),
                      key=lambda r: (self.order.get(r["key"], len(self.order)), r["key"]))
        frame = pd.DataFrame(rows, columns=_columns(rows))
        return mark_fronts(frame)

    def write(self, final: bool = False) -> None:
        """The table, whole, to ``points.parquet`` and ``points.csv`` in the output folder."""
        if self.out is None:
            return
        frame, objectives = self.table()
        meta = {"code_version": self.code, "space": self.space.text,
                "space_name": self.space.name, "objectives": objectives,
                "complete": final and not self.plans}
        for path in write_table(Path(self.out), frame, meta):
            self.files.add(path)


def write_table(folder: Path, frame, meta: dict) -> list[Path]:
    """``frame`` as ``points.parquet`` (``meta`` in its schema metadata) and
    ``points.csv``, each written whole (``files.write_file``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from spikekal.files import write_file

    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           META_KEY: json.dumps(meta).encode()})
    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    parquet, csv = folder / f"{TABLE}.parquet", folder / f"{TABLE}.csv"
    write_file(parquet, buffer.getvalue(), "--out")
    counts = {name: "Int64" for name in CELL_COUNTS if name in frame.columns}
    write_file(csv, frame.astype(counts).to_csv(index=False), "--out")
    return [parquet, csv]


def _columns(rows: list[dict]) -> list[str]:
    """Every column of the rows, in the table's order: what the row is, its knobs, its
    measures, how it was measured."""
    from spikekal.api.space import allowed_knobs

    head = ["scenario", "point"]
    tail = ["origin", "trial", "seeds", "steps", "after", "hardware", "accuracy_s",
            "cost_s", "hardware_s", "code_version", "key"]
    names = list(dict.fromkeys(name for row in rows for name in row))
    knobs = [n for n in names if n in allowed_knobs()]
    rest = [n for n in names if n not in head + knobs + tail]
    return head + knobs + rest + tail


def make_row(space: Space, plan: _Plan, results: dict[str, TaskResult], key: str,
             code: str) -> dict[str, Any]:
    """A row of the table from its tasks' results: the point, the measures, what failed."""
    errors: list[str] = []

    def value(job):
        result = results[job.key]
        if not result.ok:
            errors.append(f"{measure.KINDS[type(job)]}: {result.error}")
            return None
        return result.value

    row: dict[str, Any] = {"scenario": plan.scenario, "point": _point_text(plan.point)}
    row.update({k: _cell(v) for k, v in plan.point.items()})
    row["status"], row["error"] = "ok", ""
    states = reported_names(plan.scenario)
    accuracy = [value(j) for j in plan.jobs["accuracy"]]
    refs = [value(j) for j in plan.jobs["references"]]
    row["neurons"] = next((a["neurons"] for a in accuracy if a), None)
    saturated = {}
    for seed, a in zip(space.seeds, accuracy, strict=True):
        if a and a["saturations"]:
            saturated[seed] = a["saturations"]
    if saturated:
        errors.append("saturation: " + "; ".join(
            f"seed {seed}: " + ", ".join(f"{q} {n}" for q, n in counts.items())
            for seed, counts in saturated.items()))
    mse = _mean([a["mse"] for a in accuracy if a]) if all(accuracy) else None
    kf = _mean([r["kf"] for r in refs if r]) if all(refs) else None
    oracle = _mean([r["oracle"] for r in refs if r]) if all(refs) else None
    for prefix, values in (("mse", mse), ("kf_mse", kf), ("oracle_mse", oracle)):
        for i, state in enumerate(states):
            row[f"{prefix}_{state}"] = None if values is None else values[i]
    row["ratio_kf"] = _ratio(mse, kf)
    row["ratio_oracle"] = _ratio(mse, oracle)
    cost = value(plan.jobs["cost"][0])
    for name, column in COST_FIELDS.items():
        row[column] = None if cost is None else cost[name]
    hw = value(plan.jobs["hardware"][0]) if plan.jobs["hardware"] else None
    for name in HARDWARE_FIELDS:
        row[name] = None if hw is None else hw[name]
    fmax = row["fmax_mhz"]
    row["us_per_step"] = (row["cycles"] / fmax if fmax and row["cycles"] is not None
                          else None)
    row["hardware_note"] = ("no hardware figures (hardware.measure = none)"
                            if space.hardware.measure == "none" else "" if hw is None else
                            f"{hw['source']}; fmax {hw['fmax_note'] or 'place and route'}")
    if errors:
        row["status"], row["error"] = "failed", " | ".join(errors)
    row["pareto"] = False
    row.update(origin=plan.origin, trial=plan.trial, seeds=",".join(map(str, space.seeds)),
               steps=space.steps, after=space.after, hardware=space.hardware.label)
    row["accuracy_s"] = round(sum(results[j.key].seconds for j in plan.jobs["accuracy"]), 3)
    row["cost_s"] = round(results[plan.jobs["cost"][0].key].seconds, 3)
    row["hardware_s"] = hw["seconds"] if hw else None
    row["code_version"], row["key"] = code, key
    return row


def _point_text(point: dict) -> str:
    """A point's knobs in the space's order: ``lanes=2 ticks=8``."""
    return " ".join(f"{k}={json.dumps(_cell(v))}".replace('"', "") for k, v in point.items())


def _cell(value):
    """A knob value as a table cell (a list of state inputs as text: ``[0, 1]``)."""
    return json.dumps(list(value)) if isinstance(value, (tuple, list)) else value


def _mean(per_seed: list[list[float]]) -> list[float]:
    return np.mean(np.asarray(per_seed, dtype=float), axis=0).tolist()


def _ratio(mse, reference) -> float | None:
    """The mean over the reported states of the MSE's ratio to ``reference``'s."""
    if mse is None or reference is None:
        return None
    return float(np.mean(np.asarray(mse) / np.asarray(reference)))
