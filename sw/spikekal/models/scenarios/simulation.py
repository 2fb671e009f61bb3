"""Seeded runs of a model file: ``simulate(model, seed, **options) -> Scenario``.

The truth starts at x0 plus a Gaussian draw of ``x0_spread`` (default: the square root
of P0's diagonal), then per step moves by the filters' own f(x) (``truth = "model"``) or
by ``substeps`` classical RK4 steps of dx/dt (``truth = "rk4"``), plus a draw of Q; each
observation is H x plus a draw of R; with ``miss_prob`` a row is missed (NaN). The
filters assume ``q_mismatch`` Q and ``r_mismatch`` R, the oracle the true ones; with
``noise_step`` both change by ``step_q``, ``step_r`` at ``step_at`` of the run. The
draws come in that order from one ``numpy`` Generator seeded with ``seed``.

Options: any simulation setting, any constant (``dt`` included) by name, and ``q`` /
``r``: a noise level for the constants the file names as ``q_level`` / ``r_level`` (one
value for all, or one each).
"""
from __future__ import annotations

import math

import numpy as np

from spikekal.errors import UserError
from spikekal.models.modelfile.build import build_model
from spikekal.models.modelfile.reader import SETTINGS, ModelFile, check_setting
from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.noise import gaussian_draws, scheduled, step_schedule

NOISE_LEVELS = ("q", "r")


def parameters(model: ModelFile, **options) -> tuple[dict, dict]:
    """(settings, constant overrides) of ``options`` on top of the file's, each checked."""
    settings = dict(model.settings)
    overrides: dict[str, float] = {}
    for key, value in options.items():
        if key in SETTINGS:
            settings[key] = check_setting(
                key, value, lambda reason, k=key: UserError(f"scenario option {k} {reason}"))
        elif key in model.constants or key in model.levels:
            names = model.levels.get(key, (key,))
            values = value if isinstance(value, (tuple, list)) else (value,) * len(names)
            if len(values) != len(names):
                raise UserError(f"scenario option {key} takes 1 or {len(names)} value(s) "
                                f"({', '.join(names)}), got {len(values)}")
            for name, v in zip(names, values, strict=True):
                overrides[name] = _number(key, v)
        else:
            known = sorted(set(SETTINGS) | set(model.constants) | set(model.levels))
            raise UserError(f"scenario {model.name!r} has no option {key!r}; options: "
                            f"{', '.join(known)}")
    return settings, overrides


def _number(key: str, value) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(float(value))):
        raise UserError(f"scenario option {key} must be a finite number, got {value!r}")
    value = float(value)
    if key in NOISE_LEVELS and value < 0:
        raise UserError(f"scenario option {key} must be >= 0, got {value}")
    if key == "dt" and value <= 0:
        raise UserError(f"scenario option dt must be > 0, got {value}")
    return value


def simulate(model: ModelFile, seed: int, **options) -> Scenario:
    """One seeded run of ``model`` (docs above)."""
    settings, overrides = parameters(model, **options)
    values = model.values(overrides)
    plant = build_model(model, values)
    Q0, R0, P0 = (model.matrix(k, values) for k in ("Q", "R", "P0"))
    check_noise(model, Q0, R0, P0)
    x0 = model.vector("x0", values)
    spread = (model.vector("x0_spread", values) if "x0_spread" in model.vectors
              else np.sqrt(np.diag(P0)))
    T, n = settings["steps"], model.n
    Q_true = scheduled(Q0, step_schedule(T, settings["noise_step"], settings["step_at"],
                                         settings["step_q"]))
    R_true = scheduled(R0, step_schedule(T, settings["noise_step"], settings["step_at"],
                                         settings["step_r"]))
    rng = np.random.default_rng(seed)
    x = x0 + spread * rng.standard_normal(n)
    w = gaussian_draws(rng, Q_true)
    v = gaussian_draws(rng, R_true)
    truth = np.empty((T, n))
    move = _truth_step(model, plant, values, settings)
    with np.errstate(all="ignore"):
        for t in range(T):
            x = move(x) + w[t]
            truth[t] = x
    if not np.isfinite(truth).all():
        step = int(np.flatnonzero(~np.isfinite(truth).all(axis=1))[0])
        raise UserError(f"{model.path}: the simulated truth diverges at step {step} (dt "
                        f"{values['dt']:g}); check the model, dt and the noise")
    obs = truth @ plant.H.T + v
    if settings["miss_prob"] > 0:
        obs[rng.random(T) < settings["miss_prob"]] = np.nan
    params = dict(settings, **values)
    for level, names in model.levels.items():
        params[level] = tuple(values[c] for c in names)
    return Scenario(
        name=model.name, state_names=model.states, dt=values["dt"], model=plant,
        Q=settings["q_mismatch"] * Q0, R=settings["r_mismatch"] * R0,
        Q_true=Q_true, R_true=R_true, x0=x0, P0=P0, truth=truth, obs=obs,
        reported=model.reported, burn_in=settings["burn_in"], params=params,
        network=dict(model.network))


def check_noise(model: ModelFile, Q, R, P0) -> None:
    """At the options' values: R positive definite, Q and P0 positive semi-definite."""
    for key, M, definite in (("Q", Q, False), ("R", R, True), ("P0", P0, False)):
        if not np.all(np.isfinite(M)) or not np.array_equal(M, M.T):
            raise model.error(("model", key), "is not a finite symmetric matrix at these "
                                              "option values")
        smallest = float(np.linalg.eigvalsh(M).min())
        if smallest < (1e-300 if definite else -1e-12 * max(1.0, float(np.abs(M).max()))):
            raise model.error(("model", key), f"is not positive {'' if definite else 'semi-'}"
                                              f"definite at these option values (smallest "
                                              f"eigenvalue {smallest:.3g})")


def _truth_step(model: ModelFile, plant, values: dict, settings: dict):
    """The truth's move over one step (without the process noise)."""
    if settings["truth"] == "model":
        return plant.f
    from spikekal.models.scenarios.nonlinear import Written

    assert model.dxdt is not None, "the reader checks rk4 has dxdt"
    field = Written(tuple(e.text for e in model.dxdt), model.states, values).function()
    return lambda x: rk4(field, x, values["dt"], settings["substeps"])


def rk4(field, x: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """The flow of dx/dt = field(x) over dt by ``substeps`` classical RK4 steps, in plain
    floats (``field`` takes the state's components and returns a tuple)."""
    h = dt / substeps
    s = [float(v) for v in x]
    n = len(s)
    for _ in range(substeps):
        k1 = field(*s)
        k2 = field(*(s[i] + 0.5 * h * k1[i] for i in range(n)))
        k3 = field(*(s[i] + 0.5 * h * k2[i] for i in range(n)))
        k4 = field(*(s[i] + h * k3[i] for i in range(n)))
        s = [s[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(n)]
    return np.array(s)
