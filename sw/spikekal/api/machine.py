"""Spike-Kal on the machine, checked bit for bit: the job of ``spikekal run``.

Compile the scenario's Spike-Kal to firmware, run the golden fixed-point model on the
same program object and the firmware on an engine (the ISS, pysim or Verilator), compare
every host-trace word (each step's x and K, then the learnt weights, decoder constants
and exponents), and measure the cost (instructions and cycles per step during and after
the teacher phase, CPI, the NFU's share of the cycles, code and data size).
``accuracy_table`` puts the machine's accuracy beside the float Spike-Kal, the KF/EKF
and the oracle.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from spikekal.analysis.energy import PhaseEnergy
from spikekal.compiler.build import Build
from spikekal.engines.simulate import ENGINES
from spikekal.errors import UserError
from spikekal.machine.outcome import Outcome
from spikekal.machine.words import signed32
from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint.golden import GoldenRun, Layout, teacher_end
from spikekal.models.fixedpoint.kernels import VARIANTS
from spikekal.models.scenarios.base import Scenario
from spikekal.nfu.config import LANES, NFUConfig

CONTEXT_ROWS = 12            # commit-trace rows shown before a divergence
PROGRESS_SECONDS = 10.0      # a slow engine's progress line at most this often
INSTRUCTION_LIMIT = 2_000_000_000


@dataclass(frozen=True)
class PhaseCost:
    """The machine's cost per filter step over one phase of a run."""

    steps: int
    cycles_per_step: float
    instructions_per_step: float


@dataclass(frozen=True)
class MachineCosts:
    """What a run cost on the engine: per phase (``teacher phase``, ``after training``),
    and over the whole run."""

    phases: dict[str, PhaseCost]
    cycles: int
    instructions: int
    cpi: float
    nfu_share: float                # the NFU's cycles over all cycles
    code_bytes: int
    data_bytes: int
    energy: dict[str, PhaseEnergy] = field(default_factory=dict)   # per phase, counted on the ISS

    @property
    def teacher_phase(self) -> PhaseCost | None:
        return self.phases.get("teacher phase")

    @property
    def after_training(self) -> PhaseCost | None:
        return self.phases.get("after training")


@dataclass(frozen=True)
class WordDivergence:
    """The first host-trace word the machine wrote differently (or did not write): its
    step (``"end"``: the learnt state after the steps), the quantity and index it holds,
    both values as signed words (None: not written), the scale of one unit, and the
    commit-trace lines up to the store of that word (when the trace was recorded)."""

    word: int
    step: int | str
    quantity: str
    index: int | tuple[int, int] | None
    scale: float
    golden: int | None
    machine: int | None
    context: tuple[str, ...] = ()


@dataclass
class MachineRun:
    """What ``run_on_machine`` found."""

    scenario: Scenario
    config: NetworkConfig
    golden: GoldenRun
    build: Build
    outcome: Outcome
    engine: str
    lanes: int
    words: list[int]
    divergence: WordDivergence | None
    profile: dict[str, tuple[int, int]]
    costs: MachineCosts
    rows: list | None = None           # the commit trace (ROW_FIELDS rows), when recorded
    accuracy: dict[str, list[float]] = field(default_factory=dict)
    no_nfu: bool = False
    variant: str = "spikekal"
    tool: str = ""                     # what simulated it, e.g. the Verilator release
    notes: list[str] = field(default_factory=list)   # said under the accuracy table

    @property
    def equal(self) -> bool:
        return self.divergence is None

    def summary(self, scenario: str | None = None, obs: str | None = None) -> dict:
        """The JSON summary ``spikekal run --out`` writes (``run.json``): the run's settings
        (``scenario`` as it was asked for, the observations' CSV), its outcome and costs."""
        from spikekal.models.fixedpoint.golden import decode

        final = decode(self.words, self.golden.layout, self.config)[2]
        divergence = None
        if self.divergence is not None:
            divergence = {k: v for k, v in asdict(self.divergence).items()
                          if k != "context" or v}
        return {"scenario": scenario or self.scenario.name, "seed": self.scenario.seed,
                "obs": obs, "steps": self.golden.layout.steps, "engine": self.engine,
                "engine_tool": self.tool or None, "lanes": self.lanes, "no_nfu": self.no_nfu,
                "variant": self.variant, "equal": self.equal, "divergence": divergence,
                "accuracy": self.accuracy, "notes": self.notes, "costs": asdict(self.costs),
                "saturations": self.golden.saturations, "final": final}


def run_on_machine(scenario: Scenario, *, engine: str = "iss", lanes: int = 1,
                   steps: int | None = None, no_nfu: bool = False, variant: str = "spikekal",
                   trace=False, energy: bool = True, ram_size: int | None = None,
                   config: NetworkConfig | None = None, nfu: NFUConfig = NFUConfig(),
                   progress: Callable[[str], None] | None = None) -> MachineRun:
    """Compile, run the golden model and the engine, compare; nothing is printed.

    ``steps``: the first steps of the scenario (all by default); ``lanes``: the NFU's
    LANES (the same results, other cycles); ``config``: the network configuration
    (``config_for(scenario)`` by default); ``nfu``: the NFU's sizes and widths (its
    LANES are ``lanes``); ``no_nfu``: the network in plain RV32IM;
    ``variant``: ``spikekal`` or ``kf`` (the teacher alone); ``trace``: keep the commit
    trace (``rows``), to show the instructions before a divergence (or an object whose
    ``append`` takes each row: it keeps what it chooses); ``energy``: count the activity
    for the energy model (on the ISS: with another engine, a second run on it);
    ``ram_size``: the machine's RAM (``compile_filter``'s choice by default);
    ``progress(line)`` hears each stage and, on a slow engine, the steps done."""
    from spikekal.api.compile import compile_filter

    _check_options(engine, lanes, variant)
    say = progress or (lambda text: None)
    started = time.monotonic()
    nfu = replace(nfu, lanes=lanes)
    build = compile_filter(scenario, steps=steps, no_nfu=no_nfu, variant=variant,
                           ram_size=ram_size, config=config, nfu=nfu)
    say(f"compiled {build.program.steps} steps: {build.sizes()['text']} bytes of code "
        f"({time.monotonic() - started:.1f} s)")
    return run_build(scenario, build, engine=engine, lanes=lanes, no_nfu=no_nfu, trace=trace,
                     energy=energy, progress=progress)


def run_build(scenario: Scenario, build: Build, *, engine: str = "iss", lanes: int = 1,
              no_nfu: bool = False, trace=False, energy: bool = True,
              progress: Callable[[str], None] | None = None) -> MachineRun:
    """``run_on_machine`` for a compiled ``build`` of ``scenario`` (``no_nfu``: it was
    compiled with the network in software)."""
    from spikekal.analysis import energy as energy_model
    from spikekal.engines.simulate import simulate
    from spikekal.models.fixedpoint.golden import run_golden
    from spikekal.models.fixedpoint.kernels.network import network_nfu

    _check_options(engine, lanes, build.program.variant)
    say = progress or (lambda text: None)
    config = build.program.config
    assert config is not None, "build_program gives the program its configuration"
    started = time.monotonic()
    # the unit the network runs on (docs/hardware.md): the build's sizes and widths
    nfu = network_nfu(config, lanes, build.program.nfu or NFUConfig())
    golden = run_golden(build.program, nfu=nfu)
    say(f"golden model: {len(golden.words)} words ({time.monotonic() - started:.1f} s)")
    started = time.monotonic()
    rows = ([] if trace is True else trace) if trace is not False else None
    steps_run = golden.layout.steps
    n_teacher = teacher_end(build.program) or steps_run
    counters = (energy_model.phase_counters(build, steps_run, n_teacher) if energy
                else None)
    sim = simulate(build.entry, build.segments, engine=engine, nfu=nfu, ram_size=build.ram_size,
                   max_insns=INSTRUCTION_LIMIT, trace=rows,
                   host=_StepCounter(engine, golden.layout, say),
                   activity=counters if engine == "iss" else None)
    outcome, words = sim.outcome, sim.host_trace
    say(f"{engine}: {outcome.instret} instructions, {outcome.cycles} cycles "
        f"({time.monotonic() - started:.1f} s)")
    if outcome.reason.value != "exit" or outcome.code != 0:
        raise UserError(f"the firmware did not finish on {engine}: {outcome.message()}")
    n_words = len(golden.words)
    expected = [w & 0xFFFFFFFF for w in golden.words]
    divergence = first_word_divergence(expected, words[:n_words], golden.layout, config, rows)
    profile = _profile(words[n_words:])
    costs = _costs(profile, golden, outcome, build, no_nfu)
    if counters is not None:
        if engine != "iss":    # the energy model's counts are the ISS's (exact against the RTL)
            simulate(build.entry, build.segments, nfu=nfu, ram_size=build.ram_size,
                     max_insns=INSTRUCTION_LIMIT, activity=counters)
        costs = replace(costs, energy=energy_model.phase_energy(counters, build, steps_run,
                                                                n_teacher, nfu))
    return MachineRun(scenario, config, golden, build, outcome, engine, lanes, words,
                      divergence, profile, costs, rows=rows, no_nfu=no_nfu,
                      variant=build.program.variant, tool=sim.tool)


def _check_options(engine: str, lanes: int, variant: str) -> None:
    """Every option checked before any work, a UserError naming it (the steps: the
    program's build)."""
    if engine not in ENGINES:
        raise UserError(f"engine {engine!r}: expected one of {', '.join(ENGINES)}")
    if lanes not in LANES or isinstance(lanes, bool):
        raise UserError(f"lanes {lanes!r}: expected {', '.join(map(str, LANES[:-1]))} or "
                        f"{LANES[-1]}")
    if variant not in VARIANTS:
        raise UserError(f"variant {variant!r}: expected one of {', '.join(VARIANTS)}")


class _StepCounter:
    """Progress of a slow engine: ``host(words)`` after each host-trace write; a line
    every PROGRESS_SECONDS naming the steps done."""

    def __init__(self, engine: str, layout: Layout, say: Callable[[str], None]):
        self.engine, self.layout, self.say = engine, layout, say
        self.start = self.last = time.monotonic()

    def __call__(self, words) -> None:
        now = time.monotonic()
        if now - self.last >= PROGRESS_SECONDS:
            self.last = now
            done = min(len(words) // self.layout.per_step, self.layout.steps)
            self.say(f"{self.engine}: step {done} of {self.layout.steps} "
                     f"({now - self.start:.0f} s)")


def first_word_divergence(expected, got, layout: Layout, config: NetworkConfig,
                          rows) -> WordDivergence | None:
    """The first word the machine wrote differently (or did not write): its step, the
    quantity and index it holds, both values, and the instructions before it."""
    for i in range(max(len(expected), len(got))):
        a = expected[i] if i < len(expected) else None
        b = got[i] if i < len(got) else None
        if a == b:
            continue
        step, quantity, index, scale = describe_word(i, layout, config)
        return WordDivergence(i, step, quantity, index, scale,
                              None if a is None else signed32(a),
                              None if b is None else signed32(b),
                              tuple(_context(rows, i)) if rows else ())
    return None


def describe_word(i: int, layout: Layout, config: NetworkConfig):
    """(step, quantity, index, scale) of host-trace word i: which step and quantity it
    holds, the element's index and the value of one unit."""
    per = layout.per_step
    if i < layout.steps * per:
        step, k = divmod(i, per)
        if k < layout.n:
            return step, "x", k, 2.0 ** -config.q_x
        el = layout.elements[k - layout.n]
        return step, "K", divmod(el, layout.m), 2.0 ** -config.q_k
    end = i - layout.steps * per
    name = layout.final[end] if end < len(layout.final) else "?"
    return "end", name, None, 1.0


def _context(rows, i: int) -> list[str]:
    """The commit-trace lines up to the store of host-trace word i."""
    from spikekal.machine.memory_map import HOST_TRACE
    from spikekal.machine.trace import MEM_STORE, format_row, row_fields

    stores = 0
    for r, row in enumerate(rows):
        fields = row_fields(row)
        if fields.mem == MEM_STORE and fields.mem_addr == HOST_TRACE:
            if stores == i:
                return [format_row(x) for x in rows[max(0, r - CONTEXT_ROWS):r + 1]]
            stores += 1
    return [format_row(x) for x in rows[-CONTEXT_ROWS:]]


def _profile(words) -> dict[str, tuple[int, int]]:
    """(cycle, instret) at the end of init, of the teacher phase and of the steps."""
    from spikekal.compiler.codegen import PROFILE_TAGS

    out = {}
    for k, tag in enumerate(PROFILE_TAGS):
        pair = words[2 * k:2 * k + 2]
        out[tag] = (pair[0], pair[1]) if len(pair) == 2 else (0, 0)
    return out


def _costs(profile, golden: GoldenRun, outcome: Outcome, build: Build,
           no_nfu: bool) -> MachineCosts:
    """Per-step instructions and cycles per phase, CPI, NFU share, code and data size."""
    steps = golden.layout.steps
    start, teacher, end = profile["start"], profile["teacher"], profile["end"]
    phases = {}
    taught = teacher_end(golden.program)
    n_teacher = taught or steps
    trained = taught is not None and steps > taught
    spans = {"teacher phase": (start, teacher if trained else end, n_teacher),
             "after training": (teacher, end, steps - n_teacher)}
    for name, (a, b, count) in spans.items():
        if count <= 0 or (name == "after training" and not trained):
            continue
        phases[name] = PhaseCost(count, (b[0] - a[0]) / count, (b[1] - a[1]) / count)
    nfu_cycles = 0 if no_nfu else sum(ops + latency for ops, latency in golden.nfu.values())
    sizes = build.sizes()
    return MachineCosts(phases, outcome.cycles, outcome.instret,
                        outcome.cycles / max(outcome.instret, 1),
                        nfu_cycles / max(outcome.cycles, 1), sizes["text"], sizes["data"])


def accuracy_table(run: MachineRun) -> dict[str, list[float]]:
    """Per method, the MSE of the reported states over the run's steps that have ground
    truth (empty without any): the machine, the float Spike-Kal, the KF/EKF, and the oracle when the
    true noise is known (a simulated scenario; ``run.notes`` says why it is missing)."""
    scenario, steps = run.scenario, run.golden.layout.steps
    if scenario.truth is None:
        return {}

    from dataclasses import replace

    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.kalman import make_kf, make_oracle
    from spikekal.models.filters.spikekal import make_spikekal
    from spikekal.models.fixedpoint.golden import decode
    from spikekal.models.methods import kalman_name

    cut = scenario if steps == scenario.T else replace(
        scenario, obs=scenario.obs[:steps], truth=scenario.truth[:steps],
        Q_true=None if scenario.Q_true is None else scenario.Q_true[:steps],
        R_true=None if scenario.R_true is None else scenario.R_true[:steps])
    x_machine = decode(run.words, run.golden.layout, run.config)[0]
    idx = list(scenario.reported)
    truth = scenario.truth[:steps, idx]
    table = {"Spike-Kal (fixed point, machine)": x_machine[:, idx]}
    rows: list[tuple[str, Callable]] = [("Spike-Kal (float)", make_spikekal),
                                        (kalman_name("KF", scenario), make_kf)]
    oracle = kalman_name("Oracle KF", scenario)
    if scenario.Q_true is not None and scenario.R_true is not None:
        rows.append((oracle, make_oracle))
    else:
        run.notes.append(f"no {oracle} row: the oracle is told the true noise of every step, "
                         "and the true noise of this data is unknown")
    known = ~np.isnan(truth).any(axis=1)   # a track's grid steps between its rows have none
    with np.errstate(all="ignore"):        # a diverging filter's MSE is inf, shown as such
        for name, factory in rows:
            table[name] = run_filter(factory(cut), cut)[0][:, idx]
        return {name: np.mean((est[known] - truth[known]) ** 2, axis=0).tolist()
                for name, est in table.items()}
