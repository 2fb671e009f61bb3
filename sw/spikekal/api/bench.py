"""Cycles per filter step on the machine, measured: the figures of ``spikekal bench run``.

Each figure comes from one firmware run on the ISS, whose timing model is exact against
the RTL (tests/hw), checked bit for bit against the golden model on the way. The
firmware marks the start of every step (``fx_step``) and the network's part of it
(``fx_network_begin`` .. ``fx_network_end``: coding the inputs, the NFU ticks and
the decoder reads), so the commit trace's cycle column cuts a run into steps and parts.
The steps after the teacher phase are what a trained filter costs; the KF/EKF is the
teacher alone (``--variant kf``). The mean is over a whole number of the adaptation's
periods (``pem_every`` steps: one step in D also takes the block steps), and the dearest
single step is reported beside it.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from spikekal.errors import UserError
from spikekal.models.config import NetworkConfig
from spikekal.models.scenarios import BASE_NAMES
from spikekal.nfu.config import LANES, NFUConfig

AFTER = 32                          # steps measured after the teacher phase (4 x pem_every)


@dataclass
class StepCost:
    """Mean cycles (and instructions) per step over the measured steps, and the network's part."""

    cycles: float
    instructions: float
    worst: float                    # the dearest single step
    network: float                  # cycles from fx_network_begin to fx_network_end (0 for kf)
    adaptation: float               # cycles in the teacher-free adaptation (both of its parts)
    nj: float = 0.0                 # energy per step, nJ (analysis.energy: the 45 nm model)
    nfu_nj: float = 0.0             # the NFU's part of it
    code_bytes: int = 0             # the firmware's code
    ram_size: int = 0               # the RAM it was linked for


PARTS = {"network": ("network",), "adaptation": ("adaptation",)}
"""A part of the step: the marked regions (``fx_<region>_begin`` .. ``_end``) it covers."""
MARKS = ("fx_step",) + tuple(f"fx_{region}_{end}" for regions in PARTS.values()
                             for region in regions for end in ("begin", "end"))


class _MarkRows(list):
    """A commit trace that keeps only the rows at the marks (a step's start, each part's
    begin and end): a few rows a step, whatever the step costs; ``retired[k]`` is how
    many instructions came before kept row k."""

    def __init__(self, addresses):
        super().__init__()
        self.addresses = frozenset(addresses)
        self.retired: list[int] = []
        self.rows_seen = 0

    def append(self, row) -> None:
        if row[0] in self.addresses:
            super().append(row)
            self.retired.append(self.rows_seen)
        self.rows_seen += 1


def cost_build(scenario, *, variant: str = "spikekal", no_nfu: bool = False,
               after: int = AFTER, config: NetworkConfig | None = None,
               nfu: NFUConfig = NFUConfig()):
    """The firmware ``step_cost`` runs: the teacher phase's steps
    (``NetworkConfig.teacher_end``) and ``after + 1`` more (the last has no successor), with
    ``config`` or ``config_for(scenario)``, for an NFU of ``nfu``'s sizes and widths; the
    same for every LANES."""
    from spikekal.api.compile import compile_filter
    from spikekal.models.config import config_for

    config = config or config_for(scenario)
    teacher = config.teacher_end(scenario.observed)
    steps = (teacher or scenario.T) + after + 1
    if steps > scenario.T:
        raise UserError(f"{scenario.name}: measuring {after} steps after the teacher phase of "
                        f"{config.n_train} {config.teacher_phase} needs {steps} steps; the "
                        f"scenario has {scenario.T}")
    return compile_filter(scenario, steps=steps, no_nfu=no_nfu, variant=variant,
                          config=config, nfu=nfu)


def step_cost(scenario, *, variant: str = "spikekal", lanes: int = 1, no_nfu: bool = False,
              after: int = AFTER, config: NetworkConfig | None = None,
              nfu: NFUConfig = NFUConfig(), build=None) -> StepCost:
    """The cost of the ``after`` steps that follow the teacher phase of ``scenario``, with the
    network configuration ``config`` (``config_for(scenario)`` by default) on an NFU of
    ``nfu``'s sizes and widths at ``lanes`` (``build``: that firmware, ``cost_build``'s,
    when it is compiled already)."""
    from spikekal.api.machine import run_build
    from spikekal.machine.trace import row_fields

    build = build or cost_build(scenario, variant=variant, no_nfu=no_nfu, after=after,
                                config=config, nfu=nfu)
    steps = build.program.steps
    at = {s.name: s.value for s in build.linked.symbols if s.name in MARKS}
    rows = _MarkRows(at.values())
    run = run_build(scenario, build, lanes=lanes, trace=rows)
    if not run.equal:
        raise UserError(f"{scenario.name}: the machine differs from the golden model "
                        f"({run.divergence}); no cost figures from a wrong run")
    assert run.rows is not None, "run with a trace"
    fields = [row_fields(r) for r in run.rows]
    pc = np.array([f.pc for f in fields], dtype=np.int64)
    cycle = np.array([f.cycle for f in fields], dtype=np.int64)
    starts = np.flatnonzero(pc == at["fx_step"])
    if len(starts) != steps:
        raise RuntimeError(f"found {len(starts)} step starts in the trace, expected {steps}")
    a, b = starts[-after - 1], starts[-1]      # the after steps past the teacher phase
    parts = {}
    for part, regions in PARTS.items():
        total = 0
        for region in regions:
            if f"fx_{region}_begin" not in at:
                continue
            begin = [i for i in np.flatnonzero(pc == at[f"fx_{region}_begin"]) if a <= i < b]
            end = [i for i in np.flatnonzero(pc == at[f"fx_{region}_end"]) if a <= i < b]
            total += int(np.sum(cycle[end]) - np.sum(cycle[begin]))
        parts[part] = total / after
    each = np.diff(cycle[starts[-after - 1:]])        # the cycles of each measured step
    spent = run.costs.energy["after training"]        # the same steps (energy.phase_counters)
    return StepCost(float(cycle[b] - cycle[a]) / after,
                    float(rows.retired[b] - rows.retired[a]) / after, float(each.max()),
                    **parts, nj=spent.nj_per_step, nfu_nj=spent.nfu_nj_per_step,
                    code_bytes=build.sizes()["text"], ram_size=build.ram_size)


@dataclass
class ScenarioCosts:
    """One scenario's step: Spike-Kal at each LANES, with the network in software, and
    the KF/EKF alone."""

    n: int
    m: int
    lanes: dict[int, StepCost]
    no_nfu: StepCost
    kf: StepCost


@dataclass
class BenchCosts:
    """Every figure of ``spikekal bench run`` (``after_steps``: the steps measured after
    the teacher phase): per scenario (or model file) its costs."""

    after_steps: int
    scenarios: dict[str, ScenarioCosts]

    def to_json(self) -> dict[str, Any]:
        """The figures as JSON data (``spikekal bench run --out``), LANES as string keys."""
        data = asdict(self)
        for row in data["scenarios"].values():
            row["lanes"] = {str(k): v for k, v in row["lanes"].items()}
        return data


def bench_costs(scenarios=BASE_NAMES, models=(), lanes=LANES, after: int = AFTER,
                progress: Callable[[str], None] | None = None) -> BenchCosts:
    """Every figure of ``spikekal bench run``: per scenario, and per model file of
    ``models`` (ModelFiles: their seed-0 run), the Spike-Kal step at each LANES, with the
    network in software, and the KF/EKF step. ``progress(line)`` hears each stage."""
    from spikekal.models.scenarios import make
    from spikekal.models.scenarios.simulation import simulate

    say = progress or (lambda text: None)
    out = BenchCosts(after, {})
    runs = [(name, make(name, 0)) for name in scenarios]
    runs += [(model.name, simulate(model, 0)) for model in models]
    for name, sc in runs:
        say(f"{name}: Spike-Kal compiled, one image for every LANES")
        build = cost_build(sc, after=after)
        per_lane = {}
        for lane in lanes:
            say(f"{name}: Spike-Kal at LANES {lane} on the ISS")
            per_lane[lane] = step_cost(sc, lanes=lane, after=after, build=build)
        say(f"{name}: Spike-Kal with the network in software (--no-nfu) on the ISS")
        no_nfu = step_cost(sc, no_nfu=True, after=after)
        say(f"{name}: the KF/EKF on the ISS")
        out.scenarios[name] = ScenarioCosts(sc.n, sc.m, per_lane, no_nfu,
                                            step_cost(sc, variant="kf", after=after))
    return out


def full_run_seconds(repeat: int, scenario: str = "linear") -> list[float]:
    """Wall seconds of ``spikekal run SCENARIO`` on the ISS (compile, golden, ISS, compare),
    one sample per repetition."""
    from spikekal.api.machine import run_on_machine
    from spikekal.models.scenarios import make

    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        run = run_on_machine(make(scenario, 0))
        times.append(time.perf_counter() - started)
        if not run.equal:
            raise UserError(f"{scenario}: the machine differs from the golden model")
    return times
