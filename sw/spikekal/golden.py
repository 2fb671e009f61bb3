"""The golden fixed-point Spike-Kal: the filter in integers, exactly as the firmware
computes it.

``run_golden(scenario)`` builds the fixed-point program (``spikekal.fixedpoint``),
runs it in Python on the golden NFU model (the functions the ISS calls) and decodes
its host-trace words: each step's posterior x and gain elements, and at the end the
learnt weights, decoder constants and read-out exponents. The same words are what the
firmware writes to the host trace port, so a run on the machine is checked against
``GoldenRun.words`` word for word.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spikekal.config import NetworkConfig
from spikekal.errors import UserError
from spikekal.fixedpoint import ir, kernels
from spikekal.fixedpoint.python import execute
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
    program: ir.Program
    nfu: dict[str, tuple[int, int]] = field(default_factory=dict)   # phase -> (ops, latency)


def layout_of(program: ir.Program, scenario, cfg: NetworkConfig) -> Layout:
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
    return Layout(scenario.n, scenario.m, tuple(cfg.gain_elements), program.steps, names)


def decode(words, layout: Layout, cfg: NetworkConfig):
    """(x, K, final) from trace words (signed, or as the machine's unsigned words); K's
    structural zeros are 0."""
    n, m, per = layout.n, layout.m, layout.per_step
    signed = (np.asarray(words, dtype=np.int64) & 0xFFFFFFFF).astype(np.uint32).view(np.int32)
    body = signed[:layout.steps * per].astype(np.int64).reshape(layout.steps, per)
    x = body[:, :n] / 2.0 ** cfg.q_x
    K = np.zeros((layout.steps, n * m))
    K[:, list(layout.elements)] = body[:, n:] / 2.0 ** cfg.q_k
    # a run that stopped early leaves names out (its caller compares the words)
    final = dict(zip(layout.final, (int(v) for v in signed[layout.steps * per:]), strict=False))
    return x, K.reshape(layout.steps, n, m), final


def program_for(scenario, cfg: NetworkConfig | None = None, nfu: NFUConfig | None = None,
                steps: int | None = None, variant: str = "spikekal") -> ir.Program:
    """The fixed-point program of a scenario (its configuration unless one is given)."""
    from spikekal.filters.spikekal import config_for

    cfg = cfg or config_for(scenario)
    return kernels.build(scenario, cfg, nfu or NFUConfig(), variant, steps)


def run_golden(scenario, cfg: NetworkConfig | None = None, nfu: NFUConfig | None = None,
               steps: int | None = None, variant: str = "spikekal", progress=None) -> GoldenRun:
    """Run the golden fixed-point model on a scenario's observations."""
    from spikekal.filters.spikekal import config_for
    from spikekal.nfu.golden import NFU

    cfg = cfg or config_for(scenario)
    nfu = nfu or NFUConfig()
    program = kernels.build(scenario, cfg, nfu, variant, steps)
    teacher = [(0, 0)]

    def step_done(t, ctx):
        if t + 1 == cfg.n_train:
            teacher[0] = (ctx.nfu_ops, ctx.nfu_latency)
        if progress is not None:
            progress(t, ctx)

    _, ctx = execute(program, NFU(nfu), step_done)
    layout = layout_of(program, scenario, cfg)
    x, K, final = decode(ctx.out, layout, cfg)
    peaks = {q: v / 2.0 ** program.quantities[q] for q, v in ctx.stats.peak.items()}
    ops, latency = teacher[0] if program.steps >= cfg.n_train else (ctx.nfu_ops, ctx.nfu_latency)
    phases = {"teacher": (ops, latency), "after": (ctx.nfu_ops - ops, ctx.nfu_latency - latency)}
    return GoldenRun(x, K, final, list(ctx.out), layout, dict(ctx.stats.saturations), peaks,
                     program, phases)


class FixedPointSpikeKal:
    """The golden model as a filter row of the tables (``Spike-Kal (fixed point)``): it
    runs the whole scenario once, then replays x and K step by step."""

    def __init__(self, scenario):
        from spikekal.filters.spikekal import config_for

        cfg = config_for(scenario)
        try:
            self.run = run_golden(scenario, cfg)
        except ir.RangeError as exc:
            raise UserError(f"this scenario does not fit the fixed-point formats: {exc}") from None
        self.neurons = cfg.neurons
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
