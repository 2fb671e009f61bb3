"""The measurements of one design point, each a task that ``api.cluster`` can run
anywhere: plain arguments in (a frozen job), plain data out.

- ``accuracy``: the fixed-point golden model on one seed (the filter the firmware
  computes bit for bit): the MSE of each reported state over the run, and what
  saturated. LANES change no result, so a point's accuracy is shared by its LANES.
- ``references``: the KF/EKF and the oracle on the same seed and steps (floating point),
  shared by every point.
- ``cost``: cycles, instructions and energy per filter step after the teacher phase,
  measured on the ISS and checked bit for bit against the golden model
  (``api.bench.step_cost``), on the space's first seed.
- ``hardware``: area and clock of the machine with the point's NFU
  (``analysis.hardware``), shared by every point with that NFU.

Each job has a ``key``: what it computes, so equal jobs of several points run once.
"""
from __future__ import annotations

import functools
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from spikekal.analysis.hardware import HardwareSettings
from spikekal.errors import UserError
from spikekal.nfu.config import NFUConfig

Knobs = tuple[tuple[str, Any], ...]       # (name, value) pairs of a point, in the space's order


def knobs_text(knobs: Knobs) -> str:
    """A point's knobs as one canonical text (sorted by name): ``lanes=2 ticks=8``."""
    return " ".join(f"{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"
                    for k, v in sorted(knobs))


def _scenario(name: str, seed: int, steps: int | None):
    from spikekal.models.scenarios import make

    return make(name, seed, **({} if steps is None else {"steps": steps}))


def _mse(estimates: np.ndarray, scenario) -> list[float]:
    idx = list(scenario.reported)
    assert scenario.truth is not None, "the design space's scenarios are simulated"
    return np.mean((estimates[:, idx] - scenario.truth[:, idx]) ** 2, axis=0).tolist()


@dataclass(frozen=True)
class ReferenceJob:
    """The KF/EKF and the oracle on one scenario, seed and length."""

    scenario: str
    seed: int
    steps: int | None
    code: str

    @property
    def key(self) -> str:
        return f"references {self.scenario} seed={self.seed} steps={self.steps} code={self.code}"


def references(job: ReferenceJob) -> dict[str, list[float]]:
    """``{"kf": MSE per reported state, "oracle": ...}``."""
    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.kalman import make_kf, make_oracle

    scenario = _scenario(job.scenario, job.seed, job.steps)
    return {name: _mse(run_filter(factory(scenario), scenario)[0], scenario)
            for name, factory in (("kf", make_kf), ("oracle", make_oracle))}


@dataclass(frozen=True)
class AccuracyJob:
    """The golden model of one point (its knobs but LANES) on one scenario and seed."""

    scenario: str
    seed: int
    steps: int | None
    knobs: Knobs
    code: str

    @property
    def key(self) -> str:
        return (f"accuracy {self.scenario} seed={self.seed} steps={self.steps} "
                f"{knobs_text(self.knobs)} code={self.code}")


def accuracy(job: AccuracyJob) -> dict[str, Any]:
    """``{"mse": per reported state, "saturations": {quantity: count}, "neurons": n}``."""
    from spikekal.api.space import network_config, nfu_config
    from spikekal.models.fixedpoint.golden import build_program, run_golden

    knobs = dict(job.knobs)
    scenario = _scenario(job.scenario, job.seed, job.steps)
    config = network_config(scenario, knobs)
    run = run_golden(build_program(scenario, config, nfu=nfu_config(knobs)))
    saturations = {q: int(c) for q, c in sorted(run.saturations.items()) if c}
    return {"mse": _mse(run.x, scenario), "saturations": saturations,
            "neurons": config.neurons}


@dataclass(frozen=True)
class CostJob:
    """One point's cost per step on the machine: scenario, seed, knobs, steps measured."""

    scenario: str
    seed: int
    knobs: Knobs
    after: int
    code: str

    @property
    def key(self) -> str:
        return (f"cost {self.scenario} seed={self.seed} after={self.after} "
                f"{knobs_text(self.knobs)} code={self.code}")


def cost(job: CostJob) -> dict[str, float]:
    """``api.bench.StepCost``'s fields: cycles (mean, dearest), instructions, the network's
    and the adaptation's cycles, nJ and the NFU's nJ per step."""
    from spikekal.api.bench import step_cost
    from spikekal.api.space import network_config, nfu_config

    knobs = dict(job.knobs)
    scenario = _scenario(job.scenario, job.seed, None)
    nfu = nfu_config(knobs)
    measured = step_cost(scenario, lanes=nfu.lanes, after=job.after, nfu=nfu,
                         config=network_config(scenario, knobs))
    return asdict(measured)


@dataclass(frozen=True)
class HardwareJob:
    """The hardware figures of the machine with one NFU, measured as ``settings`` say."""

    nfu: NFUConfig
    settings: HardwareSettings
    code: str
    provider: Callable | None = None        # tests: a stand-in for analysis.hardware

    @property
    def key(self) -> str:
        return f"hardware {self.settings.label} {self.nfu!r} code={self.code}"


def hardware(job: HardwareJob) -> dict[str, Any]:
    """``analysis.hardware.HardwareFigures``'s fields."""
    from spikekal.analysis.hardware import hardware_figures

    provider = job.provider or hardware_figures
    return asdict(provider(job.nfu, job.settings))


Job = ReferenceJob | AccuracyJob | CostJob | HardwareJob
TASKS: dict[type, Callable] = {ReferenceJob: references, AccuracyJob: accuracy, CostJob: cost,
                               HardwareJob: hardware}
KINDS = {ReferenceJob: "references", AccuracyJob: "accuracy", CostJob: "cost",
         HardwareJob: "hardware"}


def run(job: Job):
    """Measure ``job`` here (on a Dask worker: the code there must be the client's)."""
    here = code_version()
    if job.code != here:
        raise UserError(f"this worker runs other code ({here}, the client {job.code}): "
                        "install the same spikekal on every worker")
    return TASKS[type(job)](job)


@functools.cache
def code_version() -> str:
    """The package's version and a hash of its sources (``hw.verilator.export.sources_key``,
    Amaranth's versions included): a measurement belongs to the code that made it."""
    from importlib.metadata import PackageNotFoundError, version

    from spikekal.hw.verilator.export import sources_key

    try:
        release = version("spikekal")
    except PackageNotFoundError:
        release = "unknown"
    return f"{release}+{sources_key()[:12]}"
