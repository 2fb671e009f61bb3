"""Every method that needs no true noise, run on a user's observations: the job of
``spikekal filter``. A track (models auto, cv, ca) comes with what the tracking front end
found (``spikekal.models.tracking``): noise, model, outliers, the fit check, and the raw
measurements the table compares against."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from spikekal.errors import UserError
from spikekal.models.observations import read_observations, read_track
from spikekal.models.scenarios.base import Scenario
from spikekal.models.tracking.frontend import Track

# Methods that need the true noise (the oracle) are left out for user data; of Spike-Kal's
# ablations the one-multiply rival is run, what the network has to beat.
METHODS = ("KF", "EKF", "Adaptive KF", "IMM", "SNN Kalman", "Spike-Kal",
           "Spike-Kal (one-multiply)")
# The row of the raw measurements (a track's observations before gating) in ``mse()``.
MEASUREMENTS = "(measurements)"


@dataclass
class Estimates:
    """One method's state estimates (T x n); NaN from the step it diverged at, if it did."""

    neurons: int | None
    x: np.ndarray
    diverged_at: int | None = None


@dataclass
class Filtered:
    """The methods' estimates on a scenario, in table order, and what went wrong on the
    way (a method that diverged: one line each); for a track, the front end's ``track``.
    """

    scenario: Scenario
    methods: dict[str, Estimates]
    warnings: list[str] = field(default_factory=list)
    track: Track | None = None

    def mse(self) -> dict[str, np.ndarray]:
        """Per method, the whole-run MSE of each reported state over the steps with truth
        (a track's grid steps between its rows have none), NaN for a method that
        diverged; for a track first the row MEASUREMENTS, the raw observations' MSE of
        the positions (NaN for the other states). The scenario needs truth."""
        truth, reported = self.scenario.truth, self.scenario.reported
        if truth is None:
            raise UserError("these observations have no true_* columns: there is no error "
                            "to measure")
        idx = list(reported)
        known = ~np.isnan(truth[:, idx]).all(axis=1)
        out = {}
        if self.track is not None:
            z = self.track.measurements
            raw = np.full(len(idx), np.nan)
            for k, i in enumerate(idx):
                if i < z.shape[1]:
                    both = known & ~np.isnan(z[:, i])
                    raw[k] = np.mean((z[both, i] - truth[both, i]) ** 2)
            out[MEASUREMENTS] = raw
        for name, e in self.methods.items():
            with np.errstate(all="ignore"):
                out[name] = np.mean((e.x[known][:, idx] - truth[known][:, idx]) ** 2, axis=0)
        return out


def filter_observations(path, *, model="auto", dt: float | None = None,
                        q: float | None = None, r: float | None = None,
                        progress: Callable[[str, int, int], None] | None = None) -> Filtered:
    """Read a user's CSV (``read_track`` or ``read_observations``) and run every method
    on it: ``model`` is ``auto``, ``cv``, ``ca`` (a track), ``lorenz``, a model file's
    path or a ModelFile."""
    from spikekal.models.modelfile.reader import ModelFile, read_model
    from spikekal.models.observations import MODELS, TRACK_MODELS

    if isinstance(model, str) and model in TRACK_MODELS:
        track = read_track(path, model=model, dt=dt, q=q, r=r)
        result = filter_scenario(track.scenario, progress)
        result.track = track
        return result
    if not isinstance(model, ModelFile) and str(model) not in MODELS:
        model = read_model(model)
    return filter_scenario(read_observations(path, model=model, dt=dt, q=q, r=r), progress)


def filter_scenario(scenario: Scenario,
                    progress: Callable[[str, int, int], None] | None = None) -> Filtered:
    """Every method of ``METHODS`` on ``scenario``. A method that diverges (a non-finite
    estimate, or on a linear model one that left the observations' range:
    ``models.tracking.divergence``) gives a warning and empty estimates from there on;
    the KF diverging is an error, since Spike-Kal learns from it. No library warning is
    shown (NumPy's overflow, a solver's): the check says it once. ``progress(method,
    steps done, steps)`` hears a long run go on."""
    import warnings

    from spikekal.models.filters.base import run_filter
    from spikekal.models.methods import methods_for
    from spikekal.models.tracking.divergence import diverged_at

    result = Filtered(scenario, {})
    methods = [(name, factory) for name, factory in
               methods_for(scenario).items() if name in METHODS]
    for k, (name, factory) in enumerate(methods, 1):
        label = f"{name} ({k} of {len(methods)} methods)"
        hook = None if progress is None else (
            lambda done, label=label: progress(label, done, scenario.T))
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            filt = factory(scenario)
            x = run_filter(filt, scenario, progress=hook)[0]
        bad = ~np.isfinite(x).all(axis=1)
        step = int(np.flatnonzero(bad)[0]) if bad.any() else None
        why = "non-finite estimate"
        out = None if scenario.nonlinear else diverged_at(x, scenario.obs, scenario.H,
                                                          scenario.R)
        if out is not None and (step is None or out < step):
            step, why = out, "its estimate left the observations' range"
        if step is not None:
            if not result.methods:
                raise UserError(f"{name} diverged on this data at step {step} ({why}), and "
                                "the other filters learn from it; check the model (--model) "
                                "and give other --q/--r")
            result.warnings.append(f"{name} diverged at step {step} ({why}); its estimates "
                                   "from there on are left empty")
            x = x.copy()
            x[step:] = np.nan
        result.methods[name] = Estimates(filt.neurons, x, step)
    return result
