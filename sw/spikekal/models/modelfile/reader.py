"""Reading a model file: the TOML structure, every key and value checked, each error a
``UserError`` naming the file, the line, the key and the reason.

What each key means is in docs/models.md; this module enforces it. The symbolic checks
of a nonlinear model (lowerable by the fixed point, h linear, the declared symmetry) are
``spikekal.models.modelfile.symbolic``'s, called from here so that a bad file fails when
it is read.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field

import numpy as np

from spikekal.errors import UserError
from spikekal.models.modelfile.expressions import (FUNCTIONS, PI, Expression, ExpressionError,
                                                   evaluate, parse)
from spikekal.models.modelfile.locations import Locations

TABLES = {
    "": ("name", "description", "constants", "model", "simulation", "network"),
    "model": ("states", "observations", "dt", "F", "f", "dxdt", "discretisation", "A",
              "taylor_terms", "H", "h", "Q", "R", "x0", "P0", "symmetry"),
    "simulation": ("steps", "truth", "substeps", "x0_spread", "q_mismatch", "r_mismatch",
                   "miss_prob", "noise_step", "step_at", "step_q", "step_r", "burn_in",
                   "reported", "q_level", "r_level"),
}
DISCRETISATIONS = ("euler", "taylor")
TRUTHS = ("model", "rk4")
MAX_STATES = 16                 # the network's limit (NetworkConfig.n_state)
MAX_TAYLOR_TERMS = 12
# the simulation settings: default and (kind, low, high) of the allowed range
SETTINGS: dict[str, tuple] = {
    "steps": (1000, ("int", 2, 10_000_000)),
    "truth": ("model", ("choice", TRUTHS)),
    "substeps": (10, ("int", 1, 10_000)),
    "q_mismatch": (1.0, ("float", 0.0, math.inf)),
    "r_mismatch": (1.0, ("float", 0.0, math.inf)),
    "miss_prob": (0.0, ("unit",)),
    "noise_step": (False, ("bool",)),
    "step_at": (0.5, ("unit",)),
    "step_q": (10.0, ("float", 0.0, math.inf)),
    "step_r": (1.0, ("float", 0.0, math.inf)),
    "burn_in": (0, ("int", 0, 10_000_000)),
}
POSITIVE_SETTINGS = ("q_mismatch", "r_mismatch", "step_q", "step_r")


@dataclass
class ModelFile:
    """A model file, read and checked: the names, the constants (as expressions, in file
    order), the transition (``kind``: linear, discrete, taylor), the observation, the
    noise, the start and the simulation settings. ``model.simulation`` turns it into
    seeded runs, ``model.build`` into the filters' model at given constant values."""

    path: str
    text: str
    name: str
    description: str
    states: tuple[str, ...]
    observations: tuple[str, ...]
    constants: dict[str, Expression]             # dt included, in evaluation order
    kind: str                                    # linear | discrete | taylor
    matrices: dict[str, list]                    # F, H, Q, R, P0, A: rows of Expressions
    vectors: dict[str, list]                     # x0, x0_spread
    f: list[Expression] | None                   # the discrete map (discrete, or from euler)
    dxdt: list[Expression] | None                # the vector field (rk4 truth, taylor)
    h: list[Expression] | None                   # h(x), linear (H when given as matrix)
    taylor_terms: int
    symmetry: tuple[float, ...] | None
    settings: dict
    reported: tuple[int, ...]
    levels: dict[str, tuple[str, ...]]           # option q / r -> the constants it sets
    network: dict
    locations: Locations = field(repr=False, default=None)  # type: ignore[assignment]
    symbolic: object = field(repr=False, default=None)

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.observations)

    def error(self, path: tuple, reason: str) -> UserError:
        """A UserError naming this file, the line of ``path``, the key and the reason."""
        return UserError(f"{self.path}:{self.locations.line(path)}: {_key(path)}: {reason}")

    def values(self, overrides: dict | None = None) -> dict[str, float]:
        """Every constant's value (dt included), ``overrides`` replacing some by name."""
        overrides = overrides or {}
        out: dict[str, float] = {}
        for name, expression in self.constants.items():
            if name in overrides:
                out[name] = float(overrides[name])
                continue
            where = ("model", "dt") if name == "dt" else ("constants", name)
            try:
                out[name] = evaluate(expression, out)
            except ExpressionError as exc:
                raise self.error(where, str(exc)) from None
        return out

    def matrix(self, key: str, values: dict[str, float]) -> np.ndarray:
        """A matrix of constant expressions (F, H, Q, R, P0) at ``values``."""
        rows = self.matrices[key]
        out = np.empty((len(rows), len(rows[0])))
        for i, row in enumerate(rows):
            for j, e in enumerate(row):
                out[i, j] = self._value(e, values, (*_where(key), i, j))
        return out

    def vector(self, key: str, values: dict[str, float]) -> np.ndarray:
        table = "simulation" if key == "x0_spread" else "model"
        return np.array([self._value(e, values, (table, key, i))
                         for i, e in enumerate(self.vectors[key])])

    def _value(self, e: Expression, values, path) -> float:
        try:
            return evaluate(e, values)
        except ExpressionError as exc:
            raise self.error(path, str(exc)) from None


def _where(key: str) -> tuple:
    return ("model", key)


def _key(path: tuple) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(file)"


# ---- reading ---------------------------------------------------------------------------------
def read_model(path) -> ModelFile:
    """The model file at ``path``, read and checked."""
    from spikekal.files import read_text

    return parse_model(read_text(path), str(path))


def parse_model(text: str, path: str = "<model>") -> ModelFile:
    """A model file's text, checked (``path`` names it in errors)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not a TOML file: {exc}") from None
    return _Reader(text, path, data).read()


class _Reader:
    def __init__(self, text: str, path: str, data: dict):
        self.text, self.path, self.data = text, path, data
        self.locations = Locations(text)

    def fail(self, where: tuple, reason: str) -> UserError:
        return UserError(f"{self.path}:{self.locations.line(where)}: {_key(where)}: {reason}")

    # ---- the document --------------------------------------------------------------------
    def read(self) -> ModelFile:
        self._known_keys()
        model = self._table("model", required=True)
        simulation = self._table("simulation")
        name = self._string(("name",), default=_stem(self.path))
        states = self._names(("model", "states"), MAX_STATES)
        observations = self._names(("model", "observations"), MAX_STATES)
        constants = self._constants(states)
        known = set(states) | set(constants)
        kind, f, dxdt, matrices = self._transition(model, states, constants, known)
        h = self._observation(model, states, observations, constants, matrices, known)
        n, m = len(states), len(observations)
        for key, size in (("Q", n), ("R", m), ("P0", n)):
            matrices[key] = self._matrix(("model", key), size, size, set(constants))
        vectors = {"x0": self._vector(("model", "x0"), n, set(constants))}
        if "x0_spread" in simulation:
            vectors["x0_spread"] = self._vector(("simulation", "x0_spread"), n, set(constants))
        settings = self._settings(simulation, dxdt)
        out = ModelFile(
            path=self.path, text=self.text, name=name,
            description=self._string(("description",), default=""),
            states=states, observations=observations, constants=constants, kind=kind,
            matrices=matrices, vectors=vectors, f=f, dxdt=dxdt, h=h,
            taylor_terms=self._taylor_terms(model, kind),
            symmetry=self._symmetry(model, n), settings=settings,
            reported=self._reported(simulation, states),
            levels=self._levels(simulation, constants), network=self._network(n, m),
            locations=self.locations)
        self._check_values(out)
        if kind != "linear" or h is not None:
            from spikekal.models.modelfile import symbolic
            out.symbolic = symbolic.analyse(out)
        return out

    def _known_keys(self) -> None:
        for table, keys in TABLES.items():
            data = self.data if not table else self.data.get(table, {})
            if not isinstance(data, dict):
                raise self.fail((table,), f"must be a table ([{table}]), got a "
                                          f"{type(data).__name__}")
            for key in data:
                if key not in keys:
                    raise self.fail((table, key) if table else (key,),
                                    f"unknown key; the keys of "
                                    f"{'[' + table + ']' if table else 'the file'}: "
                                    f"{', '.join(keys)}")

    def _table(self, name: str, required: bool = False) -> dict:
        if name not in self.data:
            if required:
                raise UserError(f"{self.path}:1: [{name}]: missing (the states, observations, "
                                "dt, transition, observation and noise of the model)")
            return {}
        return self.data[name]

    def _get(self, where: tuple, default=None, required: bool = False):
        table = self.data
        for part in where[:-1]:
            table = table.get(part, {})
        if where[-1] not in table:
            if required:
                raise self.fail(where[:-1], f"missing key {where[-1]!r}")
            return default
        return table[where[-1]]

    def _string(self, where: tuple, default: str) -> str:
        value = self._get(where, default)
        if not isinstance(value, str):
            raise self.fail(where, f"must be a string, got {value!r}")
        return value

    def _names(self, where: tuple, limit: int) -> tuple[str, ...]:
        value = self._get(where, required=True)
        if not isinstance(value, list) or not value:
            raise self.fail(where, f"must be a non-empty list of names, got {value!r}")
        if len(value) > limit:
            raise self.fail(where, f"at most {limit} (Spike-Kal's network), got {len(value)}")
        for i, name in enumerate(value):
            if not isinstance(name, str) or not name.isidentifier():
                raise self.fail(where + (i,), f"{name!r} is not a name (letters, digits, _)")
            if name in FUNCTIONS or name in (PI, "dt"):
                raise self.fail(where + (i,), f"{name!r} is reserved (a function, pi or dt)")
            if value.index(name) != i:
                raise self.fail(where + (i,), f"{name!r} appears twice")
        return tuple(value)

    def _constants(self, states) -> dict[str, Expression]:
        """dt, then the [constants] in file order, each over the ones before it."""
        out: dict[str, Expression] = {}
        dt = self._get(("model", "dt"), required=True)
        out["dt"] = self._expression(("model", "dt"), dt, ())
        table = self._get(("constants",), {})
        for name, value in table.items():
            where = ("constants", name)
            if not name.isidentifier() or name in FUNCTIONS or name == PI:
                raise self.fail(where, f"{name!r} cannot name a constant (a name, not a "
                                       "function or pi)")
            if name in states:
                raise self.fail(where, f"{name!r} is a state")
            if name in SETTINGS or name in TABLES["simulation"]:
                raise self.fail(where, f"{name!r} is a simulation setting's name")
            out[name] = self._expression(where, value, out)
        return out

    def _expression(self, where: tuple, value, known) -> Expression:
        try:
            return parse(value, known)
        except ExpressionError as exc:
            raise self.fail(where, str(exc)) from None

    # ---- the model -----------------------------------------------------------------------
    def _transition(self, model, states, constants, known):
        """(kind, f, dxdt, matrices) from F, f or dxdt (+ discretisation, A)."""
        n = len(states)
        given = [k for k in ("F", "f", "dxdt") if k in model]
        matrices: dict[str, list] = {}
        dxdt = self._vector(("model", "dxdt"), n, known) if "dxdt" in model else None
        if "discretisation" in model and "dxdt" not in model:
            raise self.fail(("model", "discretisation"), "goes with dxdt (the vector field "
                                                         "it discretises)")
        filters = [k for k in given if k != "dxdt"]
        if len(filters) > 1:
            raise self.fail(("model", filters[1]), f"give one of F (linear) or f "
                                                   f"(nonlinear), not both ({filters[0]})")
        if not given:
            raise self.fail(("model",), "missing the transition: F (a matrix), f (x_t = "
                                        "f(x_t-1)) or dxdt with a discretisation")
        if "F" in model:
            matrices["F"] = self._matrix(("model", "F"), n, n, set(constants))
            return "linear", None, dxdt, matrices
        if "f" in model:
            return "discrete", self._vector(("model", "f"), n, known), dxdt, matrices
        method = self._get(("model", "discretisation"), required=True)
        if method not in DISCRETISATIONS:
            raise self.fail(("model", "discretisation"), f"must be one of "
                                                         f"{', '.join(DISCRETISATIONS)}, "
                                                         f"got {method!r}")
        assert dxdt is not None
        if method == "euler":
            f = [parse(f"{s} + dt*({g.text})", known) for s, g in zip(states, dxdt,
                                                                       strict=True)]
            return "discrete", f, dxdt, matrices
        if "A" not in model:
            raise self.fail(("model", "discretisation"), "taylor needs A, the state-"
                                                         "dependent matrix with A(x) x = dxdt")
        matrices["A"] = self._matrix(("model", "A"), n, n, known)
        return "taylor", None, dxdt, matrices

    def _observation(self, model, states, observations, constants, matrices, known):
        n, m = len(states), len(observations)
        if ("H" in model) == ("h" in model):
            raise self.fail(("model",), "give the observation as one of H (a matrix) or h "
                                        "(expressions in the states)")
        if "H" in model:
            matrices["H"] = self._matrix(("model", "H"), m, n, set(constants))
            return None
        return self._vector(("model", "h"), m, known)

    def _matrix(self, where: tuple, rows: int, cols: int, known) -> list[list[Expression]]:
        """Rows of expressions: a list of lists, or a table {diagonal = [...]}."""
        value = self._get(where, required=True)
        if isinstance(value, dict):
            if set(value) != {"diagonal"}:
                raise self.fail(where, "a matrix is a list of rows or {diagonal = [...]}")
            diagonal = self._vector(where + ("diagonal",), rows, known)
            if rows != cols:
                raise self.fail(where, f"a diagonal matrix must be square, expected {rows} x "
                                       f"{cols}")
            zero = parse(0, ())
            return [[diagonal[i] if i == j else zero for j in range(cols)]
                    for i in range(rows)]
        if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
            raise self.fail(where, f"must be a matrix (a list of {rows} rows of {cols}), got "
                                   f"{value!r}")
        if len(value) != rows:
            raise self.fail(where, f"has {len(value)} rows, expected {rows} ({_shape_why(where)})")
        out = []
        for i, row in enumerate(value):
            if len(row) != cols:
                raise self.fail(where + (i,), f"has {len(row)} entries, expected {cols} "
                                              f"({_shape_why(where, columns=True)})")
            out.append([self._expression(where + (i, j), v, known) for j, v in enumerate(row)])
        return out

    def _vector(self, where: tuple, size: int, known) -> list[Expression]:
        value = self._get(where, required=True)
        if not isinstance(value, list):
            raise self.fail(where, f"must be a list of {size} values, got {value!r}")
        if len(value) != size:
            raise self.fail(where, f"has {len(value)} entries, expected {size} "
                                   f"({_shape_why(where)})")
        return [self._expression(where + (i,), v, known) for i, v in enumerate(value)]

    def _taylor_terms(self, model, kind) -> int:
        where = ("model", "taylor_terms")
        if kind != "taylor":
            if "taylor_terms" in model or "A" in model:
                key = "taylor_terms" if "taylor_terms" in model else "A"
                raise self.fail(("model", key), 'goes with discretisation = "taylor"')
            return 0
        terms = self._get(where, 5)
        if isinstance(terms, bool) or not isinstance(terms, int) or not 1 <= terms <= \
                MAX_TAYLOR_TERMS:
            raise self.fail(where, f"must be an integer in [1, {MAX_TAYLOR_TERMS}], got "
                                   f"{terms!r}")
        return terms

    def _symmetry(self, model, n) -> tuple[float, ...] | None:
        where = ("model", "symmetry")
        if "symmetry" not in model:
            return None
        value = model["symmetry"]
        if (not isinstance(value, list) or len(value) != n
                or any(v not in (1, -1) or isinstance(v, bool) for v in value)):
            raise self.fail(where, f"must be {n} signs (1 or -1), one per state, got {value!r}")
        if all(v == 1 for v in value):
            raise self.fail(where, "flips no state")
        return tuple(float(v) for v in value)

    # ---- the simulation ------------------------------------------------------------------
    def _settings(self, simulation, dxdt) -> dict:
        out = {}
        for key, (default, _) in SETTINGS.items():
            out[key] = check_setting(key, simulation.get(key, default),
                                     lambda reason, k=key: self.fail(("simulation", k), reason))
        if out["truth"] == "rk4" and dxdt is None:
            raise self.fail(("simulation", "truth"), "rk4 integrates dxdt, which [model] "
                                                     "does not give")
        if out["burn_in"] >= out["steps"]:
            raise self.fail(("simulation", "burn_in"), f"must be below steps ({out['steps']})")
        return out

    def _reported(self, simulation, states) -> tuple[int, ...]:
        where = ("simulation", "reported")
        if "reported" not in simulation:
            return tuple(range(len(states)))
        value = simulation["reported"]
        if not isinstance(value, list) or not value:
            raise self.fail(where, "must be a non-empty list of state names")
        for i, name in enumerate(value):
            if name not in states:
                raise self.fail(where + (i,), f"{name!r} is not a state ({', '.join(states)})")
        return tuple(states.index(s) for s in value)

    def _levels(self, simulation, constants) -> dict[str, tuple[str, ...]]:
        out = {}
        for option in ("q", "r"):
            key = f"{option}_level"
            where = ("simulation", key)
            if key not in simulation:
                continue
            if option in constants:
                raise self.fail(where, f"the option {option} already sets the constant "
                                       f"{option!r}")
            value = simulation[key]
            if not isinstance(value, list) or not value:
                raise self.fail(where, "must be a non-empty list of constant names")
            for i, name in enumerate(value):
                if name not in constants or name == "dt":
                    raise self.fail(where + (i,), f"{name!r} is not a constant")
            out[option] = tuple(value)
        return out

    def _network(self, n: int, m: int) -> dict:
        """The [network] table: NetworkConfig fields (the tuned constants), checked by
        building the configuration."""
        from dataclasses import fields

        from spikekal.models.config import DERIVED_FIELDS, FLOAT_ONLY_FIELDS, NetworkConfig

        table = self._get(("network",), {})
        known = {f.name for f in fields(NetworkConfig)} - set(DERIVED_FIELDS)
        for key, value in table.items():
            if key in FLOAT_ONLY_FIELDS:
                raise self.fail(("network", key), "an evidence-input setting, which only the "
                                                  "float model implements; a model file's "
                                                  "network runs on the machine too "
                                                  "(docs/spikekal.md)")
            if key not in known:
                raise self.fail(("network", key), "not a field of the network configuration "
                                                  "that a model may set (docs/spikekal.md)")
            if isinstance(value, (list, dict)):
                raise self.fail(("network", key), f"must be a number or true/false, got "
                                                  f"{value!r}")
            try:
                NetworkConfig(n_state=n, n_obs=m, **{key: value})
            except UserError as exc:
                raise self.fail(("network", key), str(exc)) from None
        try:
            NetworkConfig(n_state=n, n_obs=m, **table)
        except UserError as exc:
            raise self.fail(("network",), str(exc)) from None
        return dict(table)

    # ---- values ----------------------------------------------------------------------------
    def _check_values(self, model: ModelFile) -> None:
        """The constants evaluate, and Q, R, P0 are symmetric positive definite."""
        values = model.values()
        for key in ("Q", "R", "P0"):
            check_covariance(model, key, model.matrix(key, values))
        for key in ("F", "H"):
            if key in model.matrices:
                model.matrix(key, values)
        for key in model.vectors:
            model.vector(key, values)
        if "x0_spread" in model.vectors and (model.vector("x0_spread", values) < 0).any():
            raise model.error(("simulation", "x0_spread"), "a spread must be >= 0")


def check_covariance(model: ModelFile, key: str, M: np.ndarray) -> None:
    """A covariance (Q, R, P0) must be symmetric positive definite."""
    where = ("model", key)
    if not np.all(np.isfinite(M)):
        raise model.error(where, "has a non-finite entry")
    if not np.array_equal(M, M.T):
        i, j = (int(v) for v in np.argwhere(M != M.T)[0])
        raise model.error(where, f"is not symmetric ({key}[{i}][{j}] = {M[i, j]:g}, "
                                 f"{key}[{j}][{i}] = {M[j, i]:g})")
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        smallest = float(np.linalg.eigvalsh(M).min())
        raise model.error(where, f"is not positive definite (smallest eigenvalue "
                                 f"{smallest:.3g})") from None


def check_setting(key: str, value, fail):
    """A simulation setting's value in its range (``fail(reason)`` makes the error)."""
    kind, *bounds = SETTINGS[key][1]
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise fail(f"must be true or false, got {value!r}")
        return bool(value)
    if kind == "choice":
        if value not in bounds[0]:
            raise fail(f"must be one of {', '.join(bounds[0])}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise fail(f"must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise fail(f"must be finite, got {value!r}")
    if kind == "int":
        if int(value) != value or not bounds[0] <= value <= bounds[1]:
            raise fail(f"must be an integer in [{bounds[0]}, {bounds[1]}], got {value!r}")
        return int(value)
    value = float(value)
    if kind == "unit" and not 0 <= value <= 1:
        raise fail(f"must be in [0, 1], got {value:g}")
    if key in POSITIVE_SETTINGS and value <= 0:
        raise fail(f"must be > 0, got {value:g}")
    return value


def _shape_why(where: tuple, columns: bool = False) -> str:
    key = where[1] if len(where) > 1 else where[-1]
    if key in ("H", "h", "R"):
        return ("one per state" if columns and key == "H" else "one per observation")
    if key == "diagonal":
        return "one per row"
    return "one per state"


def _stem(path: str) -> str:
    from pathlib import Path as FilePath

    return FilePath(path).stem if path and not path.startswith("<") else "model"
