"""Every method that needs no true noise, run on a user's observations: the job of
``spikekal filter``."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from spikekal.errors import UserError
from spikekal.models.observations import read_observations
from spikekal.models.scenarios.base import Scenario

# Methods that need the true noise (the oracle) are left out for user data; of Spike-Kal's
# ablations the one-multiply rival is run, what the network has to beat.
METHODS = ("KF", "EKF", "Adaptive KF", "IMM", "SNN Kalman", "Spike-Kal",
           "Spike-Kal (one-multiply)")


@dataclass
class Estimates:
    """One method's state estimates (T x n); NaN from the step it diverged at, if it did."""

    neurons: int | None
    x: np.ndarray
    diverged_at: int | None = None


@dataclass
class Filtered:
    """The methods' estimates on a scenario, in table order, and what went wrong on the
    way (a method that diverged: one line each)."""

    scenario: Scenario
    methods: dict[str, Estimates]
    warnings: list[str] = field(default_factory=list)

    def mse(self) -> dict[str, np.ndarray]:
        """Per method, the whole-run MSE of each reported state (the scenario needs truth)."""
        from spikekal.analysis import metrics

        truth, reported = self.scenario.truth, self.scenario.reported
        if truth is None:
            raise UserError("these observations have no true_* columns: there is no error "
                            "to measure")
        return {name: metrics.run_summary(metrics.run_errors(e.x, truth, reported), 0)["mse"]
                for name, e in self.methods.items()}


def filter_observations(path, *, model="cv", dt: float | None = None,
                        q: float | None = None, r: float | None = None,
                        progress: Callable[[str, int, int], None] | None = None) -> Filtered:
    """Read a user's CSV (``read_observations``) and run every method on it: ``model``
    is ``cv``, ``lorenz``, a model file's path or a ModelFile."""
    from spikekal.models.modelfile.reader import ModelFile, read_model
    from spikekal.models.observations import MODELS

    if not isinstance(model, ModelFile) and str(model) not in MODELS:
        model = read_model(model)
    return filter_scenario(read_observations(path, model=model, dt=dt, q=q, r=r), progress)


def filter_scenario(scenario: Scenario,
                    progress: Callable[[str, int, int], None] | None = None) -> Filtered:
    """Every method of ``METHODS`` on ``scenario``. A method that diverges (a non-finite
    estimate) gives a warning and empty estimates from there on; the KF diverging is an
    error, since Spike-Kal learns from it. NumPy's overflow warnings are not shown: the
    check says it once. ``progress(method, steps done, steps)`` hears a long run go on."""
    from spikekal.models.filters.base import run_filter
    from spikekal.models.methods import methods_for

    result = Filtered(scenario, {})
    methods = [(name, factory) for name, factory in
               methods_for(scenario).items() if name in METHODS]
    for k, (name, factory) in enumerate(methods, 1):
        label = f"{name} ({k} of {len(methods)} methods)"
        hook = None if progress is None else (
            lambda done, label=label: progress(label, done, scenario.T))
        with np.errstate(all="ignore"):
            filt = factory(scenario)
            x = run_filter(filt, scenario, progress=hook)[0]
        bad = ~np.isfinite(x).all(axis=1)
        step = int(np.flatnonzero(bad)[0]) if bad.any() else None
        if step is not None:
            if not result.methods:
                raise UserError(f"{name} diverged on this data at step {step} (non-finite "
                                "estimate), and the other filters learn from it; check the "
                                "model (--model) and give other --q/--r")
            result.warnings.append(f"{name} diverged at step {step} (non-finite estimate); "
                                   "its estimates from there on are left empty")
            x = x.copy()
            x[step:] = np.nan
        result.methods[name] = Estimates(filt.neurons, x, step)
    return result
