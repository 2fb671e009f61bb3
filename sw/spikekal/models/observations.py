"""A user's CSV of observations as a scenario (``spikekal filter``, ``compile --obs``,
``run --obs``).

The CSV has a header row. A column ``t`` (optional) gives the time of each row; columns
``true_<name>`` (optional) give ground truth; every other column is an observation.
An empty observation cell is a missed frame (predict only). Model ``cv`` (default):
constant velocity, one position per observation column, velocities estimated;
model ``lorenz``: one observation column (X1) of the Lorenz system. Unless ``q``/``r``
are given, the CV filters' noise comes from the observations by the method of moments
of their second differences at several lags (``estimate_cv_noise``). The true noise of
user data is unknown, so its scenario has no true Q and R (and the tables no oracle).
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from spikekal.errors import UserError
from spikekal.models.scenarios.base import Scenario
from spikekal.numerals import LARGEST, SMALLEST, in_range, to_float

TIME_COLUMN = "t"
TRUTH_PREFIX = "true_"
# Spike-Kal's network takes at most 16 states (spikekal.models.config, n_state) and the CV
# model has two per observation column; the filters' cost grows with the cube of the state.
MAX_CV_COLUMNS = 8
# The CV model's name of the velocity of observation column ``x``.
VELOCITY_PREFIX = "V"
MODELS = ("cv", "lorenz")


def read_observations(path, *, model: str = "cv", dt: float | None = None,
                      q: float | None = None, r: float | None = None) -> Scenario:
    """The scenario of a user's CSV (above): its observations and any truth, the ``model``
    (``cv`` or ``lorenz``), the time step ``dt`` (default: the ``t`` column) and the noise
    levels the filters assume (default: estimated from the data for cv, the Lorenz
    scenario's for lorenz). There are no true Q and R."""
    if model not in MODELS:
        raise UserError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    check_options(dt, q, r)
    header, columns = read_csv(path)
    return build_scenario(path, header, columns, model=model, dt=dt, q=q, r=r)


def read_csv(path) -> tuple[list[str], dict[str, np.ndarray]]:
    """Header and numeric columns; any problem is a UserError naming file, line and column
    (a UTF-8 byte-order mark, as spreadsheets write, is accepted). Rows end at a line
    break (``\\n``, ``\\r\\n`` or ``\\r``) only, as the csv module defines them: a form feed
    or U+2028 is part of its cell."""
    from spikekal.files import read_text

    text = read_text(path)
    reader = csv.reader(io.StringIO(text, newline=""))
    numbered = []
    try:
        for row in reader:
            if any(cell.strip() for cell in row):
                numbered.append((reader.line_num, row))
    except csv.Error as exc:
        raise UserError(f"{path}:{reader.line_num}: {exc}") from None
    if not numbered:
        raise UserError(f"{path}:1: empty file; expected a header row")
    header_line, header = numbered[0]
    header = [h.strip() for h in header]
    for col, name in enumerate(header, 1):
        if not name:
            raise UserError(f"{path}:{header_line}:{col}: empty column name in the header")
        if header.index(name) != col - 1:
            raise UserError(f"{path}:{header_line}:{col}: duplicate column name {name!r}")
    data = numbered[1:]
    if len(data) < 2:
        raise UserError(f"{path}: needs at least 2 data rows, found {len(data)}")
    values = np.empty((len(data), len(header)))
    for r, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise UserError(f"{path}:{line}: expected {len(header)} fields, got {len(row)}")
        for c, cell in enumerate(row):
            values[r, c] = _number(path, line, c + 1, header[c], cell.strip())
    columns = {name: values[:, c] for c, name in enumerate(header)}
    t = columns.get(TIME_COLUMN)
    if t is not None and np.isnan(t).any():
        line = data[int(np.flatnonzero(np.isnan(t))[0])][0]
        raise UserError(f"{path}:{line}:{header.index(TIME_COLUMN) + 1}: empty time cell")
    return header, columns


def _number(path, line, col, name, cell) -> float:
    """A cell as a float; empty is NaN (a missed frame); anything else non-numeric is an
    error (``spikekal.numerals``: ``1_000`` and other scripts' digits are not numbers)."""
    if cell == "":
        return math.nan
    try:
        value = to_float(cell)
    except ValueError:
        raise UserError(f"{path}:{line}:{col}: not a number: {cell!r} (column {name!r})") from None
    if not math.isfinite(value):
        raise UserError(f"{path}:{line}:{col}: not a finite number: {cell!r} (column {name!r})")
    return value


def check_options(dt: float | None, q: float | None, r: float | None) -> None:
    """The filters' time step and noise levels, before any file is read: q finite and
    >= 0, r finite and > 0, dt finite and > 0 (None: from the data), each within the
    range the filters take (``spikekal.numerals``)."""
    if q is not None and not (math.isfinite(q) and q >= 0):
        raise UserError(f"--q must be a finite noise level >= 0, got {q}")
    if r is not None and not (math.isfinite(r) and r > 0):
        raise UserError(f"--r must be a finite noise level > 0 (the filters need some "
                        f"observation noise), got {r}")
    for flag, value in (("dt", dt), ("q", q), ("r", r)):
        if value is not None and math.isfinite(value) and value > 0 and not in_range(value):
            raise UserError(f"--{flag} {value:g}: must be between {SMALLEST:g} and "
                            f"{LARGEST:g} (the filters square it and some square that)")


def build_scenario(path, header: list[str], columns: dict, *, model: str, dt: float | None,
                   q: float | None, r: float | None) -> Scenario:
    """A Scenario (no true Q/R) from the CSV columns and the options.

    Everything the filters would overflow on is refused here, for every command that
    reads a CSV (filter, compile, run): data, time step and noise past the float range,
    and a steady-state gain that diverges (Spike-Kal's structure comes from it)."""
    from spikekal.models.scenarios.models import (LinearModel, LorenzModel, constant_velocity,
                                                  white_noise_acceleration)

    check_options(dt, q, r)
    obs_names = [h for h in header if h != TIME_COLUMN and not h.startswith(TRUTH_PREFIX)]
    if not obs_names:
        raise UserError(f"{path}: no observation columns (every column is t or true_*)")
    obs = np.column_stack([columns[name] for name in obs_names])
    if np.isnan(obs).all():
        raise UserError(f"{path}: every observation cell is empty")
    k = len(obs_names)
    if model == "cv" and k > MAX_CV_COLUMNS:
        raise UserError(f"{path}: {k} observation columns; model cv takes at most "
                        f"{MAX_CV_COLUMNS} (Spike-Kal's network has at most "
                        f"{2 * MAX_CV_COLUMNS} states, two per column)")
    for name, column in zip(obs_names, obs.T, strict=True):
        _check_scale(path, name, column)
    dt = _time_step(path, columns.get(TIME_COLUMN), dt)
    state_names = ("X1", "X2", "X3") if model == "lorenz" else _cv_names(path, obs_names)
    truth, reported = _truth(path, columns, state_names, len(obs))
    plant: LinearModel | LorenzModel
    if model == "lorenz":
        if k != 1:
            raise UserError(f"{path}: model lorenz takes exactly 1 observation column (X1), "
                            f"got {k}")
        from spikekal.models.scenarios import lorenz
        plant = LorenzModel(dt)
        q = lorenz.DEFAULTS["q"] if q is None else q
        r = lorenz.DEFAULTS["r"] if r is None else r
        Q, R = q ** 2 * np.eye(3), np.array([[r ** 2]])
        first = obs[~np.isnan(obs[:, 0])][0]
        x0, P0 = np.array([first[0], 0.0, 0.0]), np.diag([r ** 2, 100.0, 100.0])
    else:
        plant = LinearModel(constant_velocity(dt, k), np.hstack([np.eye(k), np.zeros((k, k))]))
        if q is None or r is None:
            q_est, r_est = estimate_cv_noise(path, obs, dt, obs_names)
            q, r = (q_est if q is None else q), (r_est if r is None else r)
        with np.errstate(all="ignore"):        # checked below, with what made it overflow
            Q, R = white_noise_acceleration(dt, [q] * k), r ** 2 * np.eye(k)
            first = np.array([col[~np.isnan(col)][0] for col in obs.T])
            span = np.nanmax(obs, axis=0) - np.nanmin(obs, axis=0)
            duration = dt * len(obs)
            x0 = np.concatenate([first, np.zeros(k)])
            P0 = np.diag(np.concatenate([np.full(k, max(r, 1e-9) ** 2),
                                         (span / duration) ** 2 + 1e-12]))
    scenario = Scenario(name="csv", state_names=state_names, dt=dt, model=plant, Q=Q, R=R,
                        Q_true=None, R_true=None, x0=x0, P0=P0, truth=truth, obs=obs,
                        reported=reported, burn_in=0, params={"q": float(q), "r": float(r)},
                        times=columns.get(TIME_COLUMN))
    _check_covariances(path, scenario)
    return scenario


def _cv_names(path, obs_names: list[str]) -> tuple[str, ...]:
    """The CV model's states: each observed position, then its velocity (``V`` + name).
    A velocity named like an observation column would make that name (and its
    ``true_`` column) mean two states: refused."""
    velocities = [VELOCITY_PREFIX + name for name in obs_names]
    for name, velocity in zip(obs_names, velocities, strict=True):
        if velocity in obs_names:
            raise UserError(f"{path}: column {velocity!r} is an observation, and model cv "
                            f"also names the velocity of column {name!r} {velocity!r} (so "
                            f"{TRUTH_PREFIX}{velocity} would be both); rename column "
                            f"{velocity!r}")
    return tuple(obs_names) + tuple(velocities)


def _check_covariances(path, scenario) -> None:
    """The filters' noise and start, and the steady-state gain, are finite: else the time
    step, the data's scale and the noise levels together leave the float range."""
    from spikekal.models.structure import steady_gain

    params = scenario.params
    what = (f"dt {scenario.dt:g} s, q {params['q']:.3g} and r {params['r']:.3g}")
    parts = (scenario.Q, scenario.R, scenario.P0, scenario.x0)
    if not all(np.isfinite(a).all() for a in parts) or not np.diag(scenario.R).min() > 0:
        raise UserError(f"{path}: with {what} the filters' covariances leave the "
                        "floating-point range; rescale the time or the data (other units), "
                        "or give other --q/--r")
    with np.errstate(all="ignore"):      # Spike-Kal derives its structure from this gain
        if not all(np.isfinite(a).all() for a in steady_gain(scenario)):
            raise UserError("the filters' steady-state Kalman gain diverges on this data "
                            "(the model linearised at the first observation, dt "
                            f"{scenario.dt:g} s); check --model, the data's units and --q/--r")


def _time_step(path, t, dt) -> float:
    if dt is not None:
        if not math.isfinite(dt) or dt <= 0:
            raise UserError(f"--dt must be a finite time step > 0, got {dt}")
        return dt
    if t is None:
        raise UserError(f"{path}: no column {TIME_COLUMN!r}; give the time step with --dt")
    with np.errstate(all="ignore"):        # times 1e308 apart: an infinite step, refused
        steps = np.diff(t)
        step = float(np.median(steps))
        uneven = not step > 0 or not np.abs(steps - step).max() <= 0.01 * step
    if uneven:
        raise UserError(f"{path}: column {TIME_COLUMN!r} is not evenly spaced and increasing; "
                        "resample it or give --dt")
    if not in_range(step):
        raise UserError(f"{path}: column {TIME_COLUMN!r} steps by {step:.3g}; the time step "
                        f"must be between {SMALLEST:g} and {LARGEST:g} (rescale the column, "
                        "e.g. to other units, or give --dt)")
    return step


def _truth(path, columns, state_names, T):
    """Ground truth from true_<state> columns: states without one are NaN and not reported."""
    present = [i for i, s in enumerate(state_names) if TRUTH_PREFIX + s in columns]
    if not present:
        return None, tuple(range(len(state_names)))
    truth = np.full((T, len(state_names)), np.nan)
    for i in present:
        name = TRUTH_PREFIX + state_names[i]
        column = columns[name]
        if np.isnan(column).any():
            raise UserError(f"{path}: column {name!r} has empty cells")
        largest = float(np.abs(column).max())
        if largest > LARGEST:
            raise UserError(f"{path}: column {name!r} reaches {largest:.3g}; the errors square "
                            f"it, so values must stay within {LARGEST:g} (rescale the column, "
                            "e.g. to other units)")
        truth[:, i] = column
    return truth, tuple(present)


def _check_scale(path, name: str, column: np.ndarray) -> None:
    """The filters' covariances square the data: refuse magnitudes they cannot hold."""
    values = column[~np.isnan(column)]
    if values.size == 0:
        raise UserError(f"{path}: column {name!r} has no values")
    largest, spread = float(np.abs(values).max()), float(np.ptp(values))
    if largest > LARGEST:
        raise UserError(f"{path}: column {name!r} reaches {largest:.3g}; the filters square "
                        f"the data, so values must stay within {LARGEST:g} (rescale the "
                        "column, e.g. to other units)")
    if 0 < spread < SMALLEST:
        raise UserError(f"{path}: column {name!r} varies by only {spread:.3g}; the filters "
                        f"square the data, so it must vary by {SMALLEST:g} or more (rescale "
                        "the column, e.g. to other units)")


# The least noise the fit gives, as a share of an axis's spread (see estimate_cv_noise).
FLOOR = 1e-6


def estimate_cv_noise(path, obs: np.ndarray, dt: float, names=None) -> tuple[float, float]:
    """(q, r) of a white-noise-acceleration CV model, fitted to the observations.

    Per axis, the lag-L second difference y_{t+L} - 2 y_t + y_{t-L} has variance
    6 r^2 + (2/3) q^2 (L dt)^3; fitting that line in (L dt)^3 over L = 1, 2, 4, ...
    (least squares on relative error) gives r^2 from the intercept and q^2 from the
    slope. At a fast sample rate the process term only shows at long lags, hence the
    range of L. Each axis is fitted in units of its own spread and of the time step
    (so any scale the data and the time have works alike); r is at least FLOOR of the
    axis's spread, q at least what moves it by FLOOR of its spread over the whole run;
    axes are averaged. An axis with nothing to fit (constant, or a straight line: every second
    difference zero) is a UserError naming the column, suggesting --q and --r.
    """
    r2, q2 = [], []
    T = obs.shape[0]
    lags = [L for L in (2 ** k for k in range(16)) if L <= max(1, T // 8)]
    names = names or [f"column {j + 1}" for j in range(obs.shape[1])]
    for name, y in zip(names, obs.T, strict=True):
        scale = float(np.nanmax(y) - np.nanmin(y))
        if not scale > 0:
            raise UserError(f"{path}: column {name!r} is constant: there is no noise to "
                            "estimate; give --q and --r")
        y = y / scale
        points = []
        for L in lags:
            d2 = y[2 * L:] - 2 * y[L:-L] + y[:-2 * L]
            d2 = d2[~np.isnan(d2)]
            if d2.size >= 10:
                points.append((float(L) ** 3, float(np.mean(d2 ** 2))))
        if len(points) >= 2 and not any(v > 1e-24 for _, v in points):
            raise UserError(f"{path}: column {name!r} is a straight line (every second "
                            "difference is zero): there is no noise to estimate; give --q "
                            "and --r")
        points = [(x, v) for x, v in points if v > 0]
        if len(points) < 2:
            continue
        x, v = np.array(points).T
        A = np.column_stack([np.ones_like(x), x]) / v[:, None]
        intercept, slope = np.linalg.lstsq(A, np.ones_like(v), rcond=None)[0]
        with np.errstate(over="ignore"):   # an infinite level is refused with the covariances
            r2.append(max(intercept / 6, FLOOR ** 2) * scale ** 2)
            q2.append(max(1.5 * slope, FLOOR ** 2 / T ** 3) * scale ** 2 / dt ** 3)
    if not r2:
        raise UserError(f"{path}: too few consecutive observations to estimate the noise; "
                        "give --q and --r")
    return math.sqrt(float(np.mean(q2))), math.sqrt(float(np.mean(r2)))


def _cell(value: float) -> str:
    """An estimate as written: empty where the method had diverged (NaN)."""
    return f"{value:.9g}" if np.isfinite(value) else ""


def write_estimates(file, t, state_names, estimates: dict) -> None:
    """One column per (method, state), ``t`` first when the input had it, into the open
    text ``file``."""
    names = list(estimates)
    header = (([TIME_COLUMN] if t is not None else [])
              + [f"{m}:{s}" for m in names for s in state_names])
    T = next(iter(estimates.values()))[1].shape[0]
    writer = csv.writer(file)
    writer.writerow(header)
    for i in range(T):
        row = ([repr(float(t[i]))] if t is not None else [])
        row += [_cell(estimates[m][1][i, j]) for m in names for j in range(len(state_names))]
        writer.writerow(row)
