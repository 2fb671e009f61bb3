"""A user's CSV of observations as a scenario (``spikekal filter``, ``compile --obs``,
``run --obs``).

The CSV has a header row. A column ``t`` (optional) gives the time of each row; columns
``true_<name>`` (optional) give ground truth; every other column is an observation
(``lat``/``latitude`` with ``lon``/``lng``/``longitude``: degrees, converted to east and
north metres ``E``, ``N`` at the first fix). An empty observation cell is a missed frame
(predict only). Models ``cv`` and ``ca`` (constant velocity or acceleration, one position
per observation column) and ``auto`` (default: the one the data's likelihood prefers) go
through the tracking front end (``spikekal.models.tracking``, docs/real-tracks.md): the
rows on a time grid (gaps are missed frames), positions relative to the first fix, the
noise by maximum likelihood unless ``q`` and ``r`` are given, glitches gated, the fit
checked. Model ``lorenz``: one observation column (X1) of the Lorenz system, evenly
spaced. A model file (``spikekal.models.modelfile``) names its observation columns and
brings its own Q, R, x0 and P0 (``q``, ``r`` and ``dt`` set its noise levels and time
step). The true noise of user data is unknown, so its scenario has no true Q and R (and
the tables no oracle).
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from spikekal.errors import UserError
from spikekal.models.scenarios.base import Scenario
from spikekal.models.tracking.frontend import Track
from spikekal.numerals import LARGEST, SMALLEST, in_range, to_float

TIME_COLUMN = "t"
TRUTH_PREFIX = "true_"
# Spike-Kal's network takes at most 16 states (spikekal.models.config, n_state); the CV
# model has two per observation column, CA three; the filters' cost grows with the cube of
# the state.
MAX_STATES = 16
MAX_CV_COLUMNS = MAX_STATES // 2
TRACK_MODELS = ("auto", "cv", "ca")      # the tracking front end's (spikekal.models.tracking)
MODELS = TRACK_MODELS + ("lorenz",)
PER_COLUMN = {"cv": "two", "ca": "three"}      # states per observation column
LATITUDE, LONGITUDE = ("lat", "latitude"), ("lon", "lng", "longitude")


def read_observations(path, *, model="auto", dt: float | None = None,
                      q: float | None = None, r: float | None = None) -> Scenario:
    """The scenario of a user's CSV (docs above): its observations and any truth, the
    ``model`` (``auto``, ``cv``, ``ca`` or ``lorenz``), the time step ``dt`` (default:
    the ``t`` column) and the noise levels the filters assume (default: estimated from
    the data for the tracking models, the Lorenz scenario's for lorenz); ``model`` may
    also be a ModelFile. There are no true Q and R."""
    check_options(dt, q, r)
    if not isinstance(model, str):
        header, columns = read_csv(path)
        return build_model_scenario(path, header, columns, model, dt=dt, q=q, r=r)
    if model in TRACK_MODELS:
        return read_track(path, model=model, dt=dt, q=q, r=r).scenario
    if model not in MODELS:
        raise UserError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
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


def read_track(path, *, model="auto", dt: float | None = None, q: float | None = None,
               r: float | None = None) -> Track:
    """What the tracking front end makes of a user's CSV (docs above): the scenario the
    filters run on, the time grid, the model and noise (estimated where not given), the
    gated outliers, the fit check. Everything the filters would overflow on is refused,
    as in ``build_scenario``."""
    from spikekal.models.tracking.frontend import prepare
    from spikekal.models.tracking.motion import ORDER
    from spikekal.models.tracking.timegrid import grid_times, time_grid

    check_options(dt, q, r)
    if model not in TRACK_MODELS:
        raise UserError(f"unknown model {model!r}; choose one of {', '.join(TRACK_MODELS)}")
    header, columns = read_csv(path)
    obs_names = _observation_names(path, header)
    obs_names, columns = _local_metres(path, obs_names, dict(columns))
    obs = np.column_stack([columns[name] for name in obs_names])
    if np.isnan(obs).all():
        raise UserError(f"{path}: every observation cell is empty")
    k = len(obs_names)
    shown = "cv" if model == "auto" else model
    if k * ORDER[shown] > MAX_STATES:
        raise UserError(f"{path}: {k} observation columns; model {shown} takes at most "
                        f"{MAX_STATES // ORDER[shown]} (Spike-Kal's network has at most "
                        f"{MAX_STATES} states, {PER_COLUMN[shown]} per column)")
    if model == "auto" and k * ORDER["ca"] > MAX_STATES:
        model = "cv"                     # ca would not fit Spike-Kal's network
    for name, column in zip(obs_names, obs.T, strict=True):
        _check_scale(path, name, column)
    t = columns.get(TIME_COLUMN)
    grid = time_grid(path, t, len(obs), dt)
    truth = {name.removeprefix(TRUTH_PREFIX): _truth_column(path, name, columns[name])
             for name in columns if name.startswith(TRUTH_PREFIX)}
    _check_state_names(path, obs_names, shown)
    if q is None or r is None:
        for name, column in zip(obs_names, obs.T, strict=True):
            _check_fittable(path, name, column)
    with np.errstate(all="ignore"):        # checked below, with what made it overflow
        track = prepare(obs, truth, grid, obs_names, model, q, r, grid_times(grid, t))
    _check_state_names(path, obs_names, track.model)
    _check_covariances(path, track.scenario)
    return track


def build_scenario(path, header: list[str], columns: dict, *, model: str, dt: float | None,
                   q: float | None, r: float | None) -> Scenario:
    """The Lorenz scenario (no true Q/R) of the CSV's one observation column (X1) and
    the options.

    Everything the filters would overflow on is refused here and in ``read_track``, for
    every command that reads a CSV (filter, compile, run): data, time step and noise past
    the float range, and a steady-state gain that diverges (Spike-Kal's structure comes
    from it)."""
    from spikekal.models.modelfile.build import build_model
    from spikekal.models.scenarios import builtin_model

    check_options(dt, q, r)
    if model != "lorenz":
        raise UserError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    obs_names = _observation_names(path, header)
    obs = np.column_stack([columns[name] for name in obs_names])
    if np.isnan(obs).all():
        raise UserError(f"{path}: every observation cell is empty")
    k = len(obs_names)
    for name, column in zip(obs_names, obs.T, strict=True):
        _check_scale(path, name, column)
    dt = _time_step(path, columns.get(TIME_COLUMN), dt)
    state_names = ("X1", "X2", "X3")
    truth, reported = _truth(path, columns, state_names, len(obs))
    if k != 1:
        raise UserError(f"{path}: model lorenz takes exactly 1 observation column (X1), "
                        f"got {k}")
    lorenz = builtin_model("lorenz")
    values = lorenz.values({"dt": dt})
    plant = build_model(lorenz, values)
    q = values["q"] if q is None else q
    r = values["r"] if r is None else r
    Q, R = q ** 2 * np.eye(3), np.array([[r ** 2]])
    first = obs[~np.isnan(obs[:, 0])][0]
    x0, P0 = np.array([first[0], 0.0, 0.0]), np.diag([r ** 2, 100.0, 100.0])
    scenario = Scenario(name="csv", state_names=state_names, dt=dt, model=plant, Q=Q, R=R,
                        Q_true=None, R_true=None, x0=x0, P0=P0, truth=truth, obs=obs,
                        reported=reported, burn_in=0, params={"q": float(q), "r": float(r)},
                        times=columns.get(TIME_COLUMN))
    _check_covariances(path, scenario)
    return scenario


def _observation_names(path, header: list[str]) -> list[str]:
    """The observation columns: every column but t and the true_ ones."""
    names = [h for h in header if h != TIME_COLUMN and not h.startswith(TRUTH_PREFIX)]
    if not names:
        raise UserError(f"{path}: no observation columns (every column is t or true_*)")
    return names


def _local_metres(path, names: list[str], columns: dict) -> tuple[list[str], dict]:
    """Latitude/longitude observation columns (and their true_ columns) as east and north
    metres on the tangent plane at the first fix (``models.tracking.geodesy``); other
    columns as they are."""
    from spikekal.models.tracking.geodesy import east_north

    lower = [n.lower() for n in names]
    lat = next((names[i] for i, n in enumerate(lower) if n in LATITUDE), None)
    lon = next((names[i] for i, n in enumerate(lower) if n in LONGITUDE), None)
    if lat is None and lon is None:
        return names, columns
    if lat is None or lon is None:
        raise UserError(f"{path}: column {lat or lon!r} needs its partner (latitude and "
                        "longitude together, in degrees), or convert it to metres")
    both = ~np.isnan(columns[lat]) & ~np.isnan(columns[lon])
    if not both.any():
        raise UserError(f"{path}: no row has both {lat!r} and {lon!r}")
    if np.nanmax(np.abs(columns[lat])) > 90 or np.nanmax(np.abs(columns[lon])) > 360:
        raise UserError(f"{path}: columns {lat!r}/{lon!r} are not degrees of latitude and "
                        "longitude; convert them to metres (or rename them)")
    rest = [n for n in names if n not in (lat, lon)]
    if "E" in rest or "N" in rest:
        raise UserError(f"{path}: columns E/N would collide with the metres converted from "
                        f"{lat!r}/{lon!r}; rename them")
    origin = (float(columns[lat][both][0]), float(columns[lon][both][0]))
    for prefix in ("", TRUTH_PREFIX):
        if prefix + lat in columns and prefix + lon in columns:
            columns[prefix + "E"], columns[prefix + "N"] = east_north(
                columns.pop(prefix + lat), columns.pop(prefix + lon), origin)
    return ["E", "N"] + rest, columns


def _check_fittable(path, name: str, y: np.ndarray) -> None:
    """An observation column the noise can be estimated from: enough observations, not
    constant, not a straight line (else a UserError naming the column)."""
    values = y[~np.isnan(y)]
    if values.size < 8:
        raise UserError(f"{path}: column {name!r} has {values.size} observations, too few to "
                        "estimate the noise; give --q and --r")
    scale = float(np.ptp(values))
    if not scale > 0:
        raise UserError(f"{path}: column {name!r} is constant: there is no noise to "
                        "estimate; give --q and --r")
    d2 = np.diff(y / scale, 2)
    if not np.any(np.abs(d2[~np.isnan(d2)]) > 1e-12):
        raise UserError(f"{path}: column {name!r} is a straight line (every second "
                        "difference is zero): there is no noise to estimate; give --q "
                        "and --r")


def _check_state_names(path, obs_names: list[str], model: str) -> None:
    """The states of ``model``: each observed position, then its velocity (``V`` + name)
    and for ca its acceleration (``A`` + name). A derivative named like an observation
    column would make that name (and its ``true_`` column) mean two states: refused."""
    from spikekal.models.tracking.motion import DERIVATIVES, ORDER

    for prefix, what in DERIVATIVES[:ORDER[model] - 1]:
        for name in obs_names:
            state = prefix + name
            if state in obs_names:
                raise UserError(f"{path}: column {state!r} is an observation, and model "
                                f"{model} also names the {what} of column {name!r} {state!r} "
                                f"(so {TRUTH_PREFIX}{state} would be both); rename column "
                                f"{state!r}")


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


def build_model_scenario(path, header: list[str], columns: dict, model, *, dt: float | None,
                         q: float | None, r: float | None) -> Scenario:
    """A Scenario (no true Q/R) of a model file's filters on the CSV's observation
    columns (the file's observation names, in its order)."""
    from spikekal.models.modelfile.build import build_model
    from spikekal.models.scenarios.simulation import check_noise, parameters

    known = set(model.observations) | {TIME_COLUMN}
    for name in header:
        if name not in known and not name.startswith(TRUTH_PREFIX):
            raise UserError(f"{path}: column {name!r} is neither {TIME_COLUMN}, "
                            f"{TRUTH_PREFIX}<state> nor an observation of the model "
                            f"{model.name} ({', '.join(model.observations)})")
    for name in model.observations:
        if name not in columns:
            raise UserError(f"{path}: no column {name!r}, an observation of the model "
                            f"{model.name} ({', '.join(model.observations)})")
    options = {}
    for flag, key, value in (("--dt", "dt", dt), ("--q", "q", q), ("--r", "r", r)):
        if value is None:
            continue
        if key not in model.constants and key not in model.levels:
            raise UserError(f"{flag}: the model {model.name} has no noise level {key} (a "
                            f"constant {key} or simulation.{key}_level)")
        options[key] = value
    _, overrides = parameters(model, **options)
    values = model.values(overrides)
    t = columns.get(TIME_COLUMN)
    if dt is None and t is not None:
        step = _time_step(path, t, None)
        if abs(step - values["dt"]) > 0.01 * values["dt"]:
            raise UserError(f"{path}: column {TIME_COLUMN!r} steps by {step:g} s, the model "
                            f"{model.name} by dt = {values['dt']:g} s; give --dt to use "
                            "the data's")
    obs = np.column_stack([columns[name] for name in model.observations])
    if np.isnan(obs).all():
        raise UserError(f"{path}: every observation cell is empty")
    for name, column in zip(model.observations, obs.T, strict=True):
        _check_scale(path, name, column)
    truth, reported = _truth(path, columns, model.states, len(obs))
    Q, R, P0 = (model.matrix(k, values) for k in ("Q", "R", "P0"))
    check_noise(model, Q, R, P0)
    return Scenario(name=model.name, state_names=model.states, dt=values["dt"],
                    model=build_model(model, values), Q=Q, R=R, Q_true=None, R_true=None,
                    x0=model.vector("x0", values), P0=P0, truth=truth, obs=obs,
                    reported=reported, burn_in=0, params=dict(values), times=t,
                    network=dict(model.network))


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
        truth[:, i] = _truth_column(path, name, columns[name])
    return truth, tuple(present)


def _truth_column(path, name: str, column: np.ndarray) -> np.ndarray:
    """A true_ column, full and within the range the errors square."""
    if np.isnan(column).any():
        raise UserError(f"{path}: column {name!r} has empty cells")
    largest = float(np.abs(column).max())
    if largest > LARGEST:
        raise UserError(f"{path}: column {name!r} reaches {largest:.3g}; the errors square "
                        f"it, so values must stay within {LARGEST:g} (rescale the column, "
                        "e.g. to other units)")
    return column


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
