"""The design space of ``spikekal explore``: a TOML file naming the scenarios, the seeds
and the knobs to sweep (docs/exploration.md has the format and an example).

A knob is a field of the NFU (``lanes``, the weight width ``w_bits``), a field of the
network configuration (``ticks``, ``pem_every``, ``n_train``, the ``q_*`` formats, ...:
any scalar field of ``NetworkConfig`` that the scenario's structure does not fix) or
``state_inputs``, the state components coded by input neurons (the network's input
channels, and so its neuron count). Each takes a list of values or a range
(``{start, stop, step}`` or ``{start, stop, factor}``, ``stop`` included). Every value is
checked when the file is read, by the configuration that takes it, for every scenario:
a bad file is a ``UserError`` naming the key and the allowed values, before any work.
"""
from __future__ import annotations

import functools
import itertools
import math
import tomllib
from dataclasses import dataclass, field, fields
from typing import Any

from spikekal.analysis.hardware import HardwareSettings, check_settings
from spikekal.errors import UserError
from spikekal.models.config import DERIVED_FIELDS, FLOAT_ONLY_FIELDS

# the NFU's fields a space may sweep: LANES, and the weight width, which the golden
# model, the firmware and the gateware take as a parameter (bit-exact at every width:
# tests/api/test_machine.py, tests/hw/test_spikekal_rtl.py)
NFU_KNOBS = ("lanes", "w_bits")
INPUTS_KNOB = "state_inputs"
TOP_KEYS = ("scenarios", "seeds", "steps", "after", "knobs", "hardware", "search")
HARDWARE_KEYS = ("measure", "device", "seeds", "target", "timeout")
SEARCH_KEYS = ("method", "trials", "population", "seed")
SEARCHES = {"nsga2": "NSGA-II", "tpe": "TPE"}       # a search method: its name in reports
METHODS = ("grid", *SEARCHES)
RANGE_KEYS = ("start", "stop", "step", "factor")
MAX_POINTS = 100_000                          # a grid larger than this is a mistake


@dataclass(frozen=True)
class Search:
    """How the points are chosen: every point of the grid, or a search's ``trials``
    evaluations per scenario (``nsga2``: Optuna's NSGA-II in generations of
    ``population``; ``tpe``: its multi-objective TPE, ``population`` points asked at a
    time, the first of them at random)."""

    method: str = "grid"
    trials: int = 0
    population: int = 8
    seed: int = 0


@dataclass(frozen=True)
class Space:
    """A design space: the scenarios and seeds every point is measured on, the knobs and
    their values (in the file's order), the steps of each accuracy run (None: the
    scenario's), the steps measured on the machine after the teacher phase, how the
    hardware is measured, the search, and the file's text."""

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    knobs: dict[str, tuple]
    steps: int | None = None
    after: int = 32
    hardware: HardwareSettings = field(default_factory=HardwareSettings)
    search: Search = field(default_factory=Search)
    text: str = ""
    name: str = "space"

    def grid(self) -> list[dict[str, Any]]:
        """Every point of the grid: one value per knob, the last knob varying fastest."""
        names = list(self.knobs)
        return [dict(zip(names, values, strict=True))
                for values in itertools.product(*self.knobs.values())]

    @property
    def size(self) -> int:
        return math.prod(len(v) for v in self.knobs.values())


def network_knobs() -> tuple[str, ...]:
    """The NetworkConfig fields a knob may set: neither what the scenario's model gives
    (``DERIVED_FIELDS``; state_inputs is a knob of its own) nor a float-only field."""
    from spikekal.models.config import NetworkConfig

    return tuple(f.name for f in fields(NetworkConfig)
                 if f.name not in DERIVED_FIELDS + FLOAT_ONLY_FIELDS)


def allowed_knobs() -> tuple[str, ...]:
    return NFU_KNOBS + (INPUTS_KNOB,) + network_knobs()


def read_space(path) -> Space:
    """The space in the TOML file ``path`` (errors name the file and the key)."""
    from pathlib import Path

    from spikekal.files import read_text

    return parse_space(read_text(path), str(path), Path(str(path)).stem)


def parse_space(text: str, origin: str = "space", name: str = "space") -> Space:
    """The space in TOML ``text`` (``origin`` names it in errors)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{origin}: not a TOML file: {exc}") from None
    _known(origin, "", data, TOP_KEYS)
    scenarios = _scenarios(origin, data.get("scenarios", "all"))
    seeds = _seeds(origin, data.get("seeds", 1))
    steps = data.get("steps")
    if steps is not None:
        _integer(origin, "steps", steps, 2, 1_000_000)
    after = data.get("after", 32)
    _integer(origin, "after", after, 1, 10_000)
    hardware = _hardware(origin, _table(origin, "hardware", data.get("hardware", {})))
    search = _search(origin, _table(origin, "search", data.get("search", {})))
    knobs = _knobs(origin, _table(origin, "knobs", data.get("knobs", {})), scenarios, steps)
    _check_periods(origin, after, knobs)
    space = Space(scenarios, seeds, knobs, steps, after, hardware, search, text, name)
    if space.size > MAX_POINTS:
        raise UserError(f"{origin}: the grid has {space.size} points; at most {MAX_POINTS} "
                        f"(sweep fewer values, or search: [search] method = \"nsga2\")")
    return space


def _hardware(origin: str, table: dict) -> HardwareSettings:
    """The ``[hardware]`` table: ``measure`` (none, synth, pnr; default pnr), pnr's
    ``device`` and ``seeds`` (default ecp5-25k, 1), synth's ``target`` and ``timeout``."""
    _known(origin, "hardware.", table, HARDWARE_KEYS)
    defaults = HardwareSettings()
    seeds = table.get("seeds", defaults.seeds)
    if isinstance(seeds, bool) or not isinstance(seeds, int):
        raise UserError(f"{origin}: hardware.seeds = {seeds!r}; allowed: 1..20")
    timeout = table.get("timeout", defaults.timeout)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise UserError(f"{origin}: hardware.timeout = {timeout!r}; allowed: seconds > 0")
    settings = HardwareSettings(table.get("measure", defaults.measure),
                                table.get("target", defaults.target), float(timeout),
                                table.get("device", defaults.device), seeds)
    try:
        check_settings(settings)
    except UserError as error:
        raise UserError(f"{origin}: {error}") from None
    return settings


def _check_periods(origin: str, after: int, knobs: dict) -> None:
    """The cost is a mean over whole periods of the adaptation (``pem_every`` steps: one
    step in each period also takes the block steps), so ``after`` is a multiple of each."""
    from spikekal.models.config import NetworkConfig

    for every in knobs.get("pem_every", (NetworkConfig.pem_every,)):
        if after % every:
            raise UserError(f"{origin}: after = {after}; allowed: a multiple of every "
                            f"pem_every ({every}), so the cost is a mean over whole periods "
                            "of the adaptation")


def _known(origin: str, prefix: str, table: dict, allowed) -> None:
    for key in table:
        if key not in allowed:
            raise UserError(f"{origin}: unknown key {prefix}{key}; allowed: "
                            f"{', '.join(allowed)}")


def _table(origin: str, key: str, value) -> dict:
    if not isinstance(value, dict):
        raise UserError(f"{origin}: {key} must be a table ([{key}]), got {value!r}")
    return value


def _integer(origin: str, key: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise UserError(f"{origin}: {key} = {value!r}; allowed: an integer in [{lo}, {hi}]")
    return value


def _scenarios(origin: str, value) -> tuple[str, ...]:
    from spikekal.models.scenarios import BASE_NAMES

    names = list(BASE_NAMES) if value == "all" else value
    allowed = f"\"all\" or a list of {', '.join(BASE_NAMES)}"
    if (not isinstance(names, list) or not names or len(set(map(str, names))) != len(names)
            or any(n not in BASE_NAMES for n in names)):
        raise UserError(f"{origin}: scenarios = {value!r}; allowed: {allowed}, each once")
    return tuple(names)


def _seeds(origin: str, value) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        _integer(origin, "seeds", value, 1, 10_000)
        return tuple(range(value))
    if (isinstance(value, list) and value and len(set(value)) == len(value)
            and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2 ** 32
                    for s in value)):
        return tuple(value)
    raise UserError(f"{origin}: seeds = {value!r}; allowed: a count N (seeds 0..N-1) or a "
                    "list of distinct seeds in [0, 2^32)")


def _search(origin: str, table: dict) -> Search:
    _known(origin, "search.", table, SEARCH_KEYS)
    method = table.get("method", "grid")
    if method not in METHODS:
        raise UserError(f"{origin}: search.method = {method!r}; allowed: {', '.join(METHODS)}")
    if method == "grid":
        extra = [k for k in table if k != "method"]
        if extra:
            raise UserError(f"{origin}: search.{extra[0]} needs a search: search.method = "
                            f"{' or '.join(repr(m) for m in SEARCHES)}")
        return Search()
    if "trials" not in table:
        raise UserError(f"{origin}: search.trials is missing; allowed: evaluations per "
                        "scenario, an integer in [1, 100000]")
    return Search(method, _integer(origin, "search.trials", table["trials"], 1, 100_000),
                  _integer(origin, "search.population", table.get("population", 8), 2, 10_000),
                  _integer(origin, "search.seed", table.get("seed", 0), 0, 2 ** 32 - 1))


def _knobs(origin: str, table: dict, scenarios, steps) -> dict[str, tuple]:
    allowed = allowed_knobs()
    knobs = {}
    for name, spec in table.items():
        if name not in allowed:
            raise UserError(f"{origin}: unknown knob knobs.{name}; allowed: "
                            f"{', '.join(allowed)}")
        values = _values(origin, name, spec)
        for value in values:
            _check_value(origin, name, value, scenarios, steps)
        knobs[name] = tuple(tuple(v) if isinstance(v, list) else v for v in values)
    return knobs


def _values(origin: str, name: str, spec) -> list:
    """A knob's values: a list as written, or a range expanded."""
    key = f"knobs.{name}"
    if isinstance(spec, list):
        if not spec:
            raise UserError(f"{origin}: {key} is an empty list; give at least one value")
        seen = [repr(v) for v in spec]
        if len(set(seen)) != len(seen):
            raise UserError(f"{origin}: {key} lists a value twice: {spec!r}")
        return spec
    if not isinstance(spec, dict):
        raise UserError(f"{origin}: {key} = {spec!r}; allowed: a list of values or a range "
                        "{start, stop, step} or {start, stop, factor}")
    _known(origin, f"{key}.", spec, RANGE_KEYS)
    if "start" not in spec or "stop" not in spec or ("step" in spec) == ("factor" in spec):
        raise UserError(f"{origin}: {key}: a range needs start, stop and one of step or factor")
    numbers = [spec[k] for k in spec]
    if any(isinstance(v, bool) or not isinstance(v, int) for v in numbers):
        raise UserError(f"{origin}: {key}: a range's start, stop, step and factor are integers")
    start, stop = spec["start"], spec["stop"]
    if stop < start:
        raise UserError(f"{origin}: {key}: stop {stop} is below start {start}")
    if "step" in spec:
        if spec["step"] < 1:
            raise UserError(f"{origin}: {key}.step = {spec['step']}; allowed: at least 1")
        values = list(range(start, stop + 1, spec["step"]))
    else:
        if spec["factor"] < 2 or start < 1:
            raise UserError(f"{origin}: {key}: a geometric range needs factor >= 2 and "
                            "start >= 1")
        values = []
        v = start
        while v <= stop:
            values.append(v)
            v *= spec["factor"]
    if len(values) > MAX_POINTS:
        raise UserError(f"{origin}: {key}: the range has {len(values)} values; at most "
                        f"{MAX_POINTS}")
    return values


def _check_value(origin: str, name: str, value, scenarios, steps) -> None:
    """One knob value, checked by the configuration that takes it on every scenario."""
    from spikekal.nfu.config import NFUConfig

    where = f"{origin}: knobs.{name} = {value!r}"
    if name in NFU_KNOBS:
        try:
            NFUConfig(**{name: value})
        except UserError as exc:
            raise UserError(f"{where}: {exc}") from None
        except TypeError:
            raise UserError(f"{where}: not a value of this field") from None
        return
    from spikekal.models.config import NetworkConfig

    kinds = {f.name: type(f.default) for f in fields(NetworkConfig) if f.name != "n_state"}
    if name != INPUTS_KNOB and kinds[name] is float and isinstance(value, int) \
            and not isinstance(value, bool):
        pass                                        # an integer is a number
    elif name != INPUTS_KNOB and not isinstance(value, kinds[name]):
        raise UserError(f"{where}: allowed: {_kind_name(kinds[name])} values")
    for scenario in scenarios:
        try:
            network_config(_scenario(scenario, steps), {name: value},
                           _base_config(scenario, steps))
        except UserError as exc:
            raise UserError(f"{where} ({scenario}): {exc}") from None


def _kind_name(kind) -> str:
    return {bool: "true or false", int: "integer", float: "number"}.get(kind, kind.__name__)


@functools.cache
def _scenario(name: str, steps):
    from spikekal.models.scenarios import make

    return make(name, 0, **({} if steps is None else {"steps": steps}))


def reported_names(name: str) -> tuple[str, ...]:
    """The names of the states a scenario's tables report (their MSE columns)."""
    return _scenario(name, None).reported_names


@functools.cache
def _base_config(name: str, steps):
    from spikekal.models.config import config_for

    return config_for(_scenario(name, steps))


def network_config(scenario, knobs: dict[str, Any], base=None):
    """The network configuration of ``scenario`` with the network knobs of a point set
    (the NFU's knobs are not the network's: ``nfu_config``); ``base``, when given, is
    ``config_for(scenario)`` worked out before."""
    from spikekal.models import structure
    from spikekal.models.config import config_for

    base = base or config_for(scenario)
    overrides = {k: v for k, v in knobs.items() if k not in NFU_KNOBS}
    if INPUTS_KNOB in overrides:
        inputs = overrides.pop(INPUTS_KNOB)
        if (not isinstance(inputs, (list, tuple)) or len(set(inputs)) != len(inputs)
                or any(isinstance(i, bool) or not isinstance(i, int)
                       or not 0 <= i < scenario.n for i in inputs)):
            raise UserError(f"state_inputs must be a list of distinct states in "
                            f"[0, {scenario.n - 1}] (the states of {scenario.name}), "
                            f"got {inputs!r}")
        overrides.update(state_inputs=tuple(inputs),
                         input_range=structure.input_range(scenario, tuple(inputs)))
    return base.with_(**overrides)


def nfu_config(knobs: dict[str, Any]):
    """The NFU of a point: the default NFU with the point's NFU knobs set."""
    from spikekal.nfu.config import NFUConfig

    return NFUConfig(**{k: v for k, v in knobs.items() if k in NFU_KNOBS})


def machine_nfu(scenario: str, knobs: dict[str, Any]):
    """The NFU a point runs on, as the gateware elaborates it: ``nfu_config``'s unit with
    the registers the point's network never changes fixed (``network_nfu``; the machine
    ``run_on_machine`` simulates)."""
    from spikekal.models.fixedpoint.kernels.network import network_nfu

    config = network_config(_scenario(scenario, None), knobs, _base_config(scenario, None))
    nfu = nfu_config(knobs)
    return network_nfu(config, nfu.lanes, nfu)
