"""A multi-objective search of a design space too large to grid: an Optuna sampler
(NSGA-II, ``nsga2``, or the multi-objective TPE, ``tpe``) proposes the points,
``explore``'s sweep measures them, and their rows go into the same table as a grid's
(``origin`` the method, ``trial`` its trial number).

One study per scenario (each scenario has its own front), minimising the front's
objectives (``analysis.pareto.objectives_of``: the MSE ratio to the KF/EKF, cycles or
microseconds per step, LUTs, nJ). A batch of ``population`` trials (NSGA-II's
generation; TPE's first batch at random, each later one from its model of the rows told)
is proposed, measured in parallel and told back before the next, in the order proposed,
so a seeded search is the same on any number of workers. A proposal measured before
(in this run or a resumed one) is told its row again and costs no evaluation; the
search stops after ``trials`` evaluations per scenario, or when it proposes nothing
new ten generations running (a space smaller than its budget).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from spikekal.api.space import Space
from spikekal.errors import UserError

STALE_GENERATIONS = 10


def search(space: Space, sweep) -> None:
    """Run the search of ``space`` (its ``search.method``) on ``sweep`` (an
    ``explore.Sweep``)."""
    try:
        import optuna
    except ModuleNotFoundError:
        raise UserError(f"search.method = \"{space.search.method}\" needs Optuna: pip "
                        "install 'spikekal[explore]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    distributions = {name: optuna.distributions.CategoricalDistribution(list(range(len(values))))
                     for name, values in space.knobs.items()}
    studies = {scenario: _Study(optuna, space, scenario, distributions)
               for scenario in space.scenarios}
    while any(s.open for s in studies.values()):
        batches = {name: study.propose(sweep) for name, study in studies.items() if study.open}
        for name, batch in batches.items():
            studies[name].tell(sweep, batch)


class _Study:
    """One scenario's study (NSGA-II or TPE) and its budget."""

    def __init__(self, optuna, space: Space, scenario: str, distributions: dict):
        self.optuna, self.space, self.scenario = optuna, space, scenario
        self.distributions = distributions
        self.study = optuna.create_study(
            directions=["minimize"] * (4 if space.hardware.measure != "none" else 3),
            sampler=_sampler(optuna, space.search))
        self.evaluated: set[str] = set()
        self.stale = 0
        self.objectives: tuple[str, ...] | None = None

    @property
    def open(self) -> bool:
        return (len(self.evaluated) < self.space.search.trials
                and self.stale < STALE_GENERATIONS)

    def propose(self, sweep) -> list[tuple[Any, str]]:
        """Ask a generation (at most the evaluations left) and plan its rows."""
        batch = []
        new = 0
        left = self.space.search.trials - len(self.evaluated)
        for _ in range(min(self.space.search.population, left)):
            trial = self.study.ask(self.distributions)
            point = {name: self.space.knobs[name][trial.params[name]]
                     for name in self.space.knobs}
            key = sweep.add(point, self.scenario, self.space.search.method, trial.number)
            if key not in self.evaluated:
                self.evaluated.add(key)
                new += 1
            batch.append((trial, key))
        self.stale = 0 if new else self.stale + 1
        return batch

    def tell(self, sweep, batch: list[tuple[Any, str]]) -> None:
        """Wait for the generation's rows, then tell each trial its objectives."""
        while any(sweep.row(key) is None for _, key in batch):
            sweep.wait()
        for trial, key in batch:
            values = self._values(sweep.row(key))
            if values is None:
                self.study.tell(trial, state=self.optuna.trial.TrialState.FAIL)
            else:
                self.study.tell(trial, values)

    def _values(self, row: dict) -> list[float] | None:
        """The row's objectives (chosen at the first successful row: the time is in
        microseconds if that row has a clock), None for a failed row."""
        from spikekal.analysis.pareto import ACCURACY, AREA, ENERGY, TIMES

        if row["status"] != "ok":
            return None
        if self.objectives is None:
            time = next(t for t in TIMES if _number(row.get(t)) is not None)
            area = (AREA,) if self.space.hardware.measure != "none" else ()
            self.objectives = (ACCURACY, time, *area, ENERGY)
        values = [_number(row.get(name)) for name in self.objectives]
        return [v for v in values if v is not None] if None not in values else None


def _sampler(optuna, search):
    """The Optuna sampler of ``search.method``, seeded."""
    if search.method == "tpe":
        return optuna.samplers.TPESampler(n_startup_trials=search.population, seed=search.seed)
    return optuna.samplers.NSGAIISampler(population_size=search.population, seed=search.seed)


def _number(value) -> float | None:
    """A measured number, None for a missing one (None or NaN)."""
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value


@dataclass(frozen=True)
class FrontComparison:
    """A search's front against the grid's on one scenario: the search's evaluations of
    the grid's points, the grid's front, how many of its points the search measured
    (``coverage``: their share), and the hypervolume of the search's front over the
    grid's (the objectives normalised to the grid's range, the reference 10 % past its
    worst)."""

    scenario: str
    objectives: tuple[str, ...]
    evaluations: int
    grid_points: int
    grid_front: int
    found: int
    coverage: float
    hypervolume: float


def compare_fronts(found, grid) -> dict[str, FrontComparison]:
    """Per scenario of ``grid`` (a table of ``explore`` over a whole grid), what the
    search table ``found`` found of its front (``analysis.pareto``)."""
    from spikekal.analysis.pareto import hypervolume, normalise, objectives_of, pareto_mask

    out = {}
    for scenario in dict.fromkeys(grid["scenario"]):
        full = grid[(grid["scenario"] == scenario) & (grid["status"] == "ok")]
        mine = found[(found["scenario"] == scenario) & (found["status"] == "ok")]
        if full.empty:
            continue
        names = list(objectives_of(full))
        values = full[names].to_numpy(dtype=float)
        low, high = values.min(axis=0), values.max(axis=0)
        front = values[pareto_mask(values)]
        ours = mine[names].to_numpy(dtype=float)
        ours_front = ours[pareto_mask(ours)] if len(ours) else ours
        reference = np.full(len(names), 1.1)
        zero = np.zeros(len(names))
        whole = hypervolume(normalise(front, low, high), reference, low=zero)
        part = (hypervolume(normalise(ours_front, low, high), reference, low=zero)
                if len(ours) else 0.0)
        keys = set(mine["point"])
        on_front = full[pareto_mask(values)]
        hits = int(sum(p in keys for p in on_front["point"]))
        out[scenario] = FrontComparison(scenario, tuple(names), len(mine), len(full),
                                        len(front), hits, hits / len(front),
                                        part / whole if whole > 0 else 1.0)
    return out
