"""The golden fixed-point Spike-Kal: the filter in integers, exactly as the firmware
computes it.

``build_program(scenario)`` builds the fixed-point program (``kernels``);
``run_golden(program)`` runs it in Python on the golden NFU semantics (the functions the
ISS calls) and decodes its host-trace words: each step's posterior x and gain elements,
and at the end the learnt weights, decoder constants and read-out exponents. The same
words are what the firmware writes to the host trace port, so a run on the machine is
checked against
``GoldenRun.words`` word for word.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from spikekal.errors import UserError
from spikekal.machine.words import signed32_array
from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir, kernels
from spikekal.models.fixedpoint.executor import execute
from spikekal.nfu.config import NFUConfig


@dataclass
class Layout:
    """Where each value sits in the host-trace words of a run."""

    n: int
    m: int
    elements: tuple[int, ...]
    steps: int
    final: list[str] = field(default_factory=list)      # names of the words after the steps

    @property
    def per_step(self) -> int:
        return self.n + len(self.elements)

    @property
    def words(self) -> int:
        return self.steps * self.per_step + len(self.final)


@dataclass
class GoldenRun:
    """A decoded run: per step x (T x n) and K (T x n x m) as floats, the final learnt
    state (name -> integer word), the trace words, and the statistics per quantity."""

    x: np.ndarray
    K: np.ndarray
    final: dict[str, int]
    words: list[int]
    layout: Layout
    saturations: dict[str, int]
    peaks: dict[str, float]
    program: ir.IntProgram
    nfu: dict[str, tuple[int, int]] = field(default_factory=dict)   # phase -> (ops, latency)


def layout_of(program: ir.IntProgram) -> Layout:
    """The trace layout of a program: the steps' words, then the final block's Emits."""
    final = [op.a.name if isinstance(op.a, ir.Var) else str(op.a)
             for op in ir.walk(program.final) if isinstance(op, ir.Emit)]
    # weights are read into one word each: name them by their order
    names, w = [], 0
    for name in final:
        if name == "w_read":
            names.append(f"w[{w}]")
            w += 1
        else:
            names.append(name)
    n, m = program.shape
    return Layout(n, m, tuple(_config(program).gain_elements), program.steps, names)


def decode(words, layout: Layout, config: NetworkConfig):
    """(x, K, final) from trace words (signed, or as the machine's unsigned words); K's
    structural zeros are 0."""
    n, m, per = layout.n, layout.m, layout.per_step
    signed = signed32_array(words)
    body = signed[:layout.steps * per].reshape(layout.steps, per)
    x = body[:, :n] / 2.0 ** config.q_x
    K = np.zeros((layout.steps, n * m))
    K[:, list(layout.elements)] = body[:, n:] / 2.0 ** config.q_k
    # a run that stopped early leaves names out (its caller compares the words)
    final = dict(zip(layout.final, (int(v) for v in signed[layout.steps * per:]), strict=False))
    return x, K.reshape(layout.steps, n, m), final


def teacher_end(program: ir.IntProgram) -> int | None:
    """The steps of the program's teacher phase (``NetworkConfig.teacher_end`` over its
    observed rows); None when the run ends first."""
    return _config(program).teacher_end([row is not None for row in program.obs])


def build_program(scenario, config: NetworkConfig | None = None, *, nfu: NFUConfig = NFUConfig(),
                  variant: str = "spikekal", steps: int | None = None) -> ir.IntProgram:
    """The fixed-point program of a scenario's first ``steps`` observations (all of them by
    default) with its network configuration, for an NFU of ``nfu``'s sizes: Spike-Kal,
    or with ``variant="kf"`` its teacher KF/EKF alone. The golden model runs it, the
    compiler lowers it: one object, two meanings. A given ``config`` is used as it is (its
    formats are the caller's choice); by default it is ``config_for(scenario)`` with the
    formats fitted to the float model's run on these observations (``formats.fit``)."""
    from spikekal.models.config import config_for
    from spikekal.models.fixedpoint.formats import fit

    try:
        if config is None:
            kernels.check_steps(scenario, steps)
            config = fit(scenario, config_for(scenario), steps)
        return kernels.build(scenario, config, nfu, variant, steps)
    except ir.RangeError as exc:
        raise UserError(f"this scenario does not fit the fixed-point formats: {exc}") from None
    except ValueError as exc:
        raise UserError(f"the fixed-point program cannot be built for {scenario.name}: {exc}") \
            from None


def run_golden(program: ir.IntProgram, *, nfu: NFUConfig | None = None,
               progress=None) -> GoldenRun:
    """Run the golden fixed-point model: ``program`` in Python on the golden NFU
    semantics, with ``nfu``'s LANES and registers fixed at elaboration (its sizes and
    widths must be the program's; by default the NFU it was built for).
    ``progress(t, context)`` after each step."""
    from spikekal.nfu.semantics import NFUModel

    config = _config(program)
    nfu = nfu or program.nfu or NFUConfig()
    if (program.nfu is not None
            and replace(nfu, lanes=program.nfu.lanes, fixed=program.nfu.fixed) != program.nfu):
        raise UserError("the program was built for another NFU (sizes or widths differ from "
                        "the run's); build it for this one")
    teacher = [(0, 0)]
    end = teacher_end(program)

    def step_done(t, ctx):
        if t + 1 == end:
            teacher[0] = (ctx.nfu_ops, ctx.nfu_latency)
        if progress is not None:
            progress(t, ctx)

    _, ctx = execute(program, NFUModel(nfu), step_done)
    layout = layout_of(program)
    x, K, final = decode(ctx.out, layout, config)
    peaks = {q: v / 2.0 ** program.quantities[q] for q, v in ctx.stats.peak.items()}
    trained = end is not None
    ops, latency = teacher[0] if trained else (ctx.nfu_ops, ctx.nfu_latency)
    phases = {"teacher": (ops, latency), "after": (ctx.nfu_ops - ops, ctx.nfu_latency - latency)}
    return GoldenRun(x, K, final, list(ctx.out), layout, dict(ctx.stats.saturations), peaks,
                     program, phases)


def _config(program: ir.IntProgram) -> NetworkConfig:
    if program.config is None:
        raise ValueError("a program built without a network configuration cannot be decoded")
    return program.config


class FixedPointSpikeKal:
    """The golden model as a filter row of the tables (``Spike-Kal (fixed point)``): it
    runs the whole scenario once, then replays x and K step by step."""

    def __init__(self, scenario):
        self.run = run_golden(build_program(scenario))
        self.neurons = _config(self.run.program).neurons
        self.t = -1
        n, m = scenario.n, scenario.m
        self.x = np.asarray(scenario.x0, dtype=float)
        self.K = np.zeros((n, m))
        self.H = np.asarray(scenario.H, dtype=float)
        self.P = self.Q = self.R = self.F = None

    def predict(self) -> None:
        self.t += 1

    def update(self, z) -> None:
        self.x = self.run.x[self.t]
        self.K = self.run.K[self.t]


def make_fixed_point(scenario) -> FixedPointSpikeKal:
    """The ``Spike-Kal (fixed point)`` row of a scenario."""
    return FixedPointSpikeKal(scenario)
