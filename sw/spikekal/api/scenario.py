"""The data a filter runs on: a seeded scenario, a seeded run of a model file, or a
user's CSV of observations."""
from __future__ import annotations

from pathlib import Path

from spikekal.errors import UserError
from spikekal.models.modelfile.reader import ModelFile, read_model
from spikekal.models.observations import read_observations
from spikekal.models.scenarios import NAMES, STEP_SUFFIX, make
from spikekal.models.scenarios.base import Scenario

__all__ = ["choose_scenario", "load_model", "make_scenario", "read_observations",
           "simulate_model"]


def make_scenario(name: str, seed: int = 0, **options) -> Scenario:
    """Scenario ``name`` (``linear``, ``lorenz``, ``uav``, each also with ``-step``: its
    noise changes mid-run) for ``seed``, its defaults changed by ``options``."""
    _check_seed(seed)
    return make(name, seed, **options)


def load_model(path: str | Path) -> ModelFile:
    """The model file at ``path``, read and checked (docs/models.md): a bad file is a
    UserError naming its line, the key and the reason."""
    return read_model(path)


def simulate_model(model: ModelFile | str | Path, seed: int = 0, **options) -> Scenario:
    """A seeded run of a model file (a ModelFile or its path): the truth and the
    observations its [simulation] settings describe, ``options`` changing settings,
    constants (``dt`` too) or the noise levels ``q`` and ``r``."""
    from spikekal.models.scenarios.simulation import simulate

    _check_seed(seed)
    model = model if isinstance(model, ModelFile) else read_model(model)
    scenario = simulate(model, seed, **options)
    if scenario.params["noise_step"]:
        scenario.name += STEP_SUFFIX
    scenario.seed = seed
    return scenario


def _check_seed(seed) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UserError(f"--seed must be >= 0, got {seed}")


def choose_scenario(name: str | None, *, model: ModelFile | str | Path | None = None,
                    seed: int | None = None, steps: int | None = None,
                    obs: str | Path | None = None,
                    dt: float | None = None, q: float | None = None,
                    r: float | None = None) -> Scenario:
    """The scenario firmware is compiled for: ``name`` for ``seed`` (default 0), or with
    ``obs`` (and no seed: the CSV is the data) that
    scenario's model (``lorenz`` for lorenz, otherwise the motion model the tracking front
    end chooses, as ``spikekal filter`` does) on the observations of a user's CSV, with
    the time step ``dt`` and noise levels ``q``, ``r`` the filters assume (default: the
    CSV's t column and the noise estimated from it).
    With ``model`` (a model file) instead of a name: its seeded run, or with ``obs`` its
    filters on the CSV (``dt``, ``q``, ``r`` set the model's time step and noise levels).
    ``steps`` (checked here against the data's length) is how many steps will run."""
    if (name is None) == (model is None):
        raise UserError("give a scenario or --model FILE (one of them)")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)
                              or steps < 1):
        raise UserError(f"--steps must be at least 1, got {steps}")
    if obs is not None and seed is not None:
        raise UserError("--seed goes with a named scenario (--obs gives the data itself)")
    seed = 0 if seed is None else seed
    if model is not None:
        model = model if isinstance(model, ModelFile) else read_model(model)
        options = {k: v for k, v in (("dt", dt), ("q", q), ("r", r)) if v is not None}
        if obs is None:
            scenario = simulate_model(model, seed, **options)
            where = f"{model.path}"
        else:
            scenario = read_observations(obs, model=model, dt=dt, q=q, r=r)
            where = str(obs)
    else:
        assert name is not None
        if name not in NAMES:
            raise UserError(f"unknown scenario {name!r}; choose one of {', '.join(NAMES)}")
        if obs is None:
            for flag, value in (("dt", dt), ("q", q), ("r", r)):
                if value is not None:
                    raise UserError(f"--{flag} goes with --obs (a named scenario has its own)")
            scenario = make_scenario(name, seed)
            where = f"scenario {name}"
        else:
            kind = "lorenz" if name.removesuffix(STEP_SUFFIX) == "lorenz" else "auto"
            scenario = read_observations(obs, model=kind, dt=dt, q=q, r=r)
            where = str(obs)
    if steps is not None and steps > scenario.T:
        unit = "rows" if obs is not None else "steps"
        raise UserError(f"--steps {steps}: {where} has {scenario.T} {unit}")
    return scenario
