"""Seeded scenarios: ``make(name, seed, **options) -> Scenario``.

Names: ``linear``, ``lorenz``, ``uav``; append ``-step`` (``linear-step``...) for the
variant whose noise changes mid-run (the same as passing ``noise_step=True``). ``linear``
and ``lorenz`` are model files shipped in the package (``builtin/*.toml``, simulated by
``simulation``); ``uav`` is a generator of its own (its target does not move by a
model). Options override a scenario's defaults; unknown options and out-of-range values
raise ``UserError``. The same (name, seed, options) always gives the same data.
"""
from __future__ import annotations

from functools import cache
from importlib import resources
from numbers import Real

import numpy as np

from spikekal.errors import UserError
from spikekal.models.scenarios import uav
from spikekal.models.scenarios.base import Scenario

FILES = {"linear": "linear.toml", "lorenz": "lorenz.toml"}    # the built-in model files
GENERATORS = {"uav": uav}
STEP_SUFFIX = "-step"
BASE_NAMES = ("linear", "lorenz", "uav")
NAMES = BASE_NAMES + tuple(name + STEP_SUFFIX for name in BASE_NAMES)

# Allowed range per option of a generator, checked on every element of a scalar or tuple.
_NONNEGATIVE = {"r", "outlier_std", "speed", "turn_rate", "accel", "vertical_scale",
                "burn_in"}
_POSITIVE = {"dt", "q_mismatch", "r_mismatch", "leg", "image"}
_UNIT = {"step_at", "outlier_prob", "miss_prob", "return_at"}


@cache
def builtin_model(name: str):
    """The ModelFile of a built-in scenario (``linear``, ``lorenz``)."""
    from spikekal.models.modelfile.reader import parse_model

    text = resources.files(__package__).joinpath("builtin", FILES[name]).read_text()
    return parse_model(text, f"spikekal/models/scenarios/builtin/{FILES[name]}")


def defaults(name: str) -> dict:
    """The default parameters of a scenario (a copy)."""
    base = _base(name)
    if base in FILES:
        model = builtin_model(base)
        return dict(model.settings, **model.values())
    return dict(GENERATORS[base].DEFAULTS)


def make(name: str, seed: int, **options) -> Scenario:
    """Build scenario ``name`` for ``seed`` (numpy Generator seeded with it)."""
    base = _base(name)
    if base in FILES:
        from spikekal.models.scenarios.simulation import simulate

        if name.endswith(STEP_SUFFIX):
            options = dict(options, noise_step=True)
        scenario = simulate(builtin_model(base), seed, **options)
    else:
        scenario = _generated(GENERATORS[base], name, seed, options)
    if scenario.params["noise_step"]:
        scenario.name += STEP_SUFFIX
    scenario.seed = seed
    return scenario


def _generated(module, name: str, seed: int, options: dict) -> Scenario:
    """A scenario of a generator module (uav)."""
    params = dict(module.DEFAULTS)
    if name.endswith(STEP_SUFFIX):
        params["noise_step"] = True
    for key, value in options.items():
        if key not in params:
            raise UserError(f"scenario {name!r} has no option {key!r}; "
                            f"options: {', '.join(sorted(params))}")
        params[key] = _checked(key, value, params[key])
    if name.startswith("uav") and params["step_q"] != 1.0:
        raise UserError("uav: step_q must be 1 (the uav motion is not generated from Q); "
                        "use step_r")
    return module.build(np.random.default_rng(seed), params)


def _base(name: str) -> str:
    base = name[: -len(STEP_SUFFIX)] if name.endswith(STEP_SUFFIX) else name
    if base not in BASE_NAMES:
        raise UserError(f"unknown scenario {name!r}; choose one of {', '.join(NAMES)}")
    return base


def _checked(key: str, value, default):
    """Validate one option against its range and the type of its default."""
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise UserError(f"scenario option {key} must be true or false, got {value!r}")
        return bool(value)
    values = value if isinstance(value, (tuple, list)) else (value,)
    allowed = (1, len(default)) if isinstance(default, tuple) else (1,)
    if len(values) not in allowed:
        counts = " or ".join(map(str, sorted(set(allowed))))
        raise UserError(f"scenario option {key} takes {counts} "
                        f"value(s), got {len(values)}")
    for number in values:
        if (not isinstance(number, Real) or isinstance(number, bool)
                or not np.isfinite(float(number))):
            raise UserError(f"scenario option {key} must be a finite number, got {number!r}")
        v = float(number)
        if key in _NONNEGATIVE and v < 0:
            raise UserError(f"scenario option {key} must be >= 0, got {v}")
        if key in _POSITIVE and v <= 0:
            raise UserError(f"scenario option {key} must be > 0, got {v}")
        if key in _UNIT and not 0 <= v <= 1:
            raise UserError(f"scenario option {key} must be in [0, 1], got {v}")
    if key in ("steps", "burn_in"):
        if int(value) != value or (key == "steps" and value < 2):
            at_least = " >= 2" if key == "steps" else ""
            raise UserError(f"scenario option {key} must be an integer{at_least}, got {value}")
        return int(value)
    if isinstance(default, tuple):
        return tuple(float(v) for v in values) * (len(default) if len(values) == 1 else 1)
    return float(value)


__all__ = ["BASE_NAMES", "NAMES", "STEP_SUFFIX", "Scenario", "builtin_model", "defaults",
           "make"]
