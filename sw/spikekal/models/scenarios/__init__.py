"""Seeded scenarios: ``make(name, seed, **options) -> Scenario``.

Names: ``linear``, ``lorenz``, ``uav``; append ``-step`` (``linear-step``...) for the
variant whose noise changes mid-run (the same as passing ``noise_step=True``). Options
override a scenario's DEFAULTS (see each module); unknown options and out-of-range
values raise ``UserError``. The same (name, seed, options) always gives the same data.
"""
from __future__ import annotations

from numbers import Real

import numpy as np

from spikekal.errors import UserError
from spikekal.models.scenarios import linear, lorenz, uav
from spikekal.models.scenarios.base import Scenario

GENERATORS = {"linear": linear, "lorenz": lorenz, "uav": uav}
STEP_SUFFIX = "-step"
BASE_NAMES = tuple(GENERATORS)
NAMES = BASE_NAMES + tuple(name + STEP_SUFFIX for name in BASE_NAMES)

# Allowed range per option, checked on every element of a scalar or tuple value.
_NONNEGATIVE = {"q", "r", "p0", "v0", "init_spread", "step_q", "step_r", "outlier_std",
                "speed", "turn_rate", "accel", "vertical_scale", "burn_in"}
_POSITIVE = {"dt", "q_mismatch", "r_mismatch", "leg", "image", "substeps"}
_UNIT = {"step_at", "outlier_prob", "miss_prob", "return_at"}


def defaults(name: str) -> dict:
    """The default parameters of a scenario (a copy)."""
    return dict(_generator(name).DEFAULTS)


def make(name: str, seed: int, **options) -> Scenario:
    """Build scenario ``name`` for ``seed`` (numpy Generator seeded with it)."""
    module = _generator(name)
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
    scenario = module.build(np.random.default_rng(seed), params)
    if params["noise_step"]:
        scenario.name += STEP_SUFFIX
    scenario.seed = seed
    return scenario


def _generator(name: str):
    base = name[: -len(STEP_SUFFIX)] if name.endswith(STEP_SUFFIX) else name
    if base not in GENERATORS:
        raise UserError(f"unknown scenario {name!r}; choose one of {', '.join(NAMES)}")
    return GENERATORS[base]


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
    if key == "axes":
        if value not in (1, 2, 3) or isinstance(value, bool):
            raise UserError(f"scenario option axes must be 1, 2 or 3, got {value!r}")
        return int(value)
    if key in ("steps", "substeps", "burn_in"):
        if int(value) != value or (key == "steps" and value < 2):
            at_least = " >= 2" if key == "steps" else ""
            raise UserError(f"scenario option {key} must be an integer{at_least}, got {value}")
        return int(value)
    if isinstance(default, tuple):
        return tuple(float(v) for v in values) * (len(default) if len(values) == 1 else 1)
    return float(value)


__all__ = ["BASE_NAMES", "NAMES", "STEP_SUFFIX", "Scenario", "defaults", "make"]
