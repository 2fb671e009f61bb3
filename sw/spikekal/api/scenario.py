"""The data a filter runs on: a seeded scenario, or a user's CSV of observations."""
from __future__ import annotations

from pathlib import Path

from spikekal.errors import UserError
from spikekal.models.observations import read_observations
from spikekal.models.scenarios import NAMES, STEP_SUFFIX, make
from spikekal.models.scenarios.base import Scenario

__all__ = ["choose_scenario", "make_scenario", "read_observations"]


def make_scenario(name: str, seed: int = 0, **options) -> Scenario:
    """Scenario ``name`` (``linear``, ``lorenz``, ``uav``, each also with ``-step``: its
    noise changes mid-run) for ``seed``, its defaults changed by ``options``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UserError(f"--seed must be >= 0, got {seed}")
    return make(name, seed, **options)


def choose_scenario(name: str, *, seed: int | None = None, steps: int | None = None,
                    obs: str | Path | None = None, dt: float | None = None,
                    q: float | None = None, r: float | None = None) -> Scenario:
    """The scenario firmware is compiled for: ``name`` for ``seed`` (default 0), or with
    ``obs`` (and no seed: the CSV is the data) that scenario's model (``lorenz`` for
    lorenz, constant velocity otherwise) on the observations of a user's CSV, with the
    time step ``dt`` and noise levels ``q``, ``r`` the filters assume (default: the CSV's
    t column and the noise estimated from it). ``steps`` (checked here against the data's
    length) is how many steps will run."""
    if name not in NAMES:
        raise UserError(f"unknown scenario {name!r}; choose one of {', '.join(NAMES)}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)
                              or steps < 1):
        raise UserError(f"--steps must be at least 1, got {steps}")
    if obs is None:
        for flag, value in (("dt", dt), ("q", q), ("r", r)):
            if value is not None:
                raise UserError(f"--{flag} goes with --obs (a named scenario has its own)")
        scenario = make_scenario(name, 0 if seed is None else seed)
        where = f"scenario {name}"
    else:
        if seed is not None:
            raise UserError("--seed goes with a named scenario (--obs gives the data itself)")
        model = "lorenz" if name.removesuffix(STEP_SUFFIX) == "lorenz" else "cv"
        scenario = read_observations(obs, model=model, dt=dt, q=q, r=r)
        where = str(obs)
    if steps is not None and steps > scenario.T:
        unit = "rows" if obs is not None else "steps"
        raise UserError(f"--steps {steps}: {where} has {scenario.T} {unit}")
    return scenario
