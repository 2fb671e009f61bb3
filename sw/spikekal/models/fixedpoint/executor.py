"""The fixed-point program run in Python: the golden model's arithmetic.

Each block is translated once into a Python function over the word array ``S`` (plain
integer operations, one line per operation), so a run costs about a microsecond per
operation. The semantics are those of ``spikekal.models.fixedpoint.ir``: 64-bit products and
sums that wrap like the firmware's, a rounding shift (ties up), saturation to 32 bits;
NFU instructions run on the golden NFU model through ``NFU.execute``, as the ISS runs
them. Per quantity the run counts saturations and keeps the largest magnitude stored.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from typing import Any

from spikekal.machine.words import WORD_MASK, signed32
from spikekal.models.fixedpoint import ir
from spikekal.isa.encoding import encode
from spikekal.isa.table import NFU as NFU_ROWS

_ROWS = {row.name: row for row in NFU_ROWS}
SHIFT_RANGE = (-32, 63)          # a dynamic shift is clamped to this range (as in firmware)


def wrap64(v: int) -> int:
    """v as a signed 64-bit integer (two's complement wrap-around)."""
    return ((v + (1 << 63)) & ((1 << 64) - 1)) - (1 << 63)


class Stats:
    """Saturations and the largest magnitude stored, per quantity."""

    def __init__(self):
        self.saturations: dict[str, int] = defaultdict(int)
        self.peak: dict[str, int] = defaultdict(int)


def finish(acc: int, s: int, q: str, stats: Stats) -> int:
    """The end of a Dot: wrap to 64 bits, shift by s rounding to nearest (ties up),
    saturate to 32 bits; count a saturation and record the magnitude under q."""
    acc = wrap64(acc)
    if s > 0:
        acc = wrap64(acc + (1 << (s - 1))) >> s
    elif s < 0:
        acc = wrap64(acc << -s)
    if acc > ir.INT32_MAX:
        stats.saturations[q] += 1
        acc = ir.INT32_MAX
    elif acc < ir.INT32_MIN:
        stats.saturations[q] += 1
        acc = ir.INT32_MIN
    if abs(acc) > stats.peak[q]:
        stats.peak[q] = abs(acc)
    return acc


def bitlen(a: int) -> int:
    return a.bit_length() if a > 0 else 0


def pow2exp(a: int) -> int:
    if a <= 0:
        return ir.POW2_NONE
    b = a.bit_length() - 1
    return b + ((a >> (b - 1)) & 1 if b >= 1 else 0)


def recip(a: int, q: str, stats: Stats) -> tuple[int, int]:
    """(floor(2^30 / m), e) with m the top 15 bits of a > 0 (a = m 2^e); (0, 0) for a <= 0."""
    if a <= 0:
        stats.saturations[q] += 1
        return 0, 0
    e = a.bit_length() - 15
    m = a >> e if e >= 0 else a << -e
    return (1 << 30) // m, e


def abs32(a: int) -> int:
    return ir.INT32_MAX if a == ir.INT32_MIN else abs(a)


def clamp_shift(s: int) -> int:
    return min(max(s, SHIFT_RANGE[0]), SHIFT_RANGE[1])


class Compiled:
    """The program's blocks as Python functions ``f(S, nfu, ctx)``."""

    def __init__(self, program: ir.IntProgram):
        self.program = program
        self.constants: dict[str, object] = {}
        self.init = self._function("init", program.init)
        self.step = self._function("step", program.step)
        self.final = self._function("final", program.final)

    def _function(self, name: str, ops) -> Callable[..., None]:
        lines = [f"def {name}(S, nfu, ctx):", "    stats = ctx.stats"]
        self._block(ops, lines, 1)
        lines.append("    return None")
        scope: dict[str, Any] = {
            "finish": finish, "bitlen": bitlen, "pow2exp": pow2exp, "recip": recip,
            "abs32": abs32, "signed32": signed32, "clamp_shift": clamp_shift,
            "WORD_MASK": WORD_MASK,
            **self.constants}
        exec(compile("\n".join(lines), f"<fixed-point {name}>", "exec"), scope)
        return scope[name]

    def _block(self, ops, lines, depth: int) -> None:
        pad = "    " * depth
        if not ops:
            lines.append(pad + "pass")
        for op in ops:
            for line in self._op(op, depth):
                lines.append(pad + line)

    def _op(self, op, depth: int) -> list[str]:
        R = _ref
        if isinstance(op, ir.Dot):
            terms = [("-" if len(t) == 3 and t[2] < 0 else "") + f"{R(t[0])} * {R(t[1])}"
                     for t in op.terms]
            if op.base is not None:
                terms.append(f"({R(op.base)} << {op.shift})" if op.shift >= 0
                             else f"({R(op.base)} >> {-op.shift})")
            shift = str(op.shift) if op.shift_var is None else \
                f"clamp_shift({op.shift} + {R(op.shift_var)})"
            return [f"{R(op.dst)} = finish({' + '.join(terms) or '0'}, {shift}, "
                    f"{op.dst.quantity!r}, stats)"]
        if isinstance(op, ir.Clamp):
            return [f"{R(op.dst)} = min(max({R(op.a)}, {R(op.lo)}), {R(op.hi)})"]
        if isinstance(op, ir.Select):
            return [f"{R(op.dst)} = {R(op.a)} if {R(op.cond)} else {R(op.b)}"]
        if isinstance(op, ir.Compare):
            symbol = {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "==", "ne": "!="}
            return [f"{R(op.dst)} = 1 if {R(op.a)} {symbol[op.relation]} {R(op.b)} else 0"]
        if isinstance(op, ir.Abs):
            return [f"{R(op.dst)} = abs32({R(op.a)})"]
        if isinstance(op, ir.Bitlen):
            return [f"{R(op.dst)} = bitlen({R(op.a)})"]
        if isinstance(op, ir.Pow2Exp):
            return [f"{R(op.dst)} = pow2exp({R(op.a)})"]
        if isinstance(op, (ir.Profile, ir.Mark)):
            return ["pass"]
        if isinstance(op, ir.Recip):
            return [f"{R(op.dst)}, {R(op.exponent)} = recip({R(op.a)}, {op.dst.quantity!r}, stats)"]
        if isinstance(op, ir.If):
            lines = [f"if {R(op.cond)}:"]
            inner: list[str] = []
            self._block(op.then, inner, 1)
            lines += inner
            if op.orelse:
                lines.append("else:")
                inner = []
                self._block(op.orelse, inner, 1)
                lines += inner
            return lines
        if isinstance(op, ir.Nfu):
            row = _ROWS[op.name]
            key = f"ROW_{row.name.replace('.', '_')}"
            self.constants[key] = row
            word = encode(row, imm=op.imm) if row.fmt == "I" else 0
            call = f"nfu.execute({key}, {word}, {R(op.rs1)} & WORD_MASK, {R(op.rs2)} & WORD_MASK)"
            lines = [f"rd, latency = {call}", "ctx.nfu_ops += 1", "ctx.nfu_latency += latency"]
            if op.rd is not None:
                lines.append(f"{R(op.rd)} = signed32(rd)")
            return lines
        if isinstance(op, ir.Emit):
            return [f"ctx.out.append({R(op.a)})"]
        if isinstance(op, ir.LoadObs):
            lines = ["row = ctx.row"]
            for j, v in enumerate(op.dst):
                lines.append(f"{R(v)} = row[{j}] if row is not None else 0")
            lines.append(f"{R(op.missing)} = 1 if row is None else 0")
            return lines
        raise TypeError(f"not a fixed-point operation: {op!r}")


def _ref(a) -> str:
    return f"S[{a.index}]" if isinstance(a, ir.Var) else str(int(a))


class Context:
    """What a block sees besides the words: the observation row, the host trace words,
    the statistics, and the NFU instructions run and their summed latency."""

    def __init__(self):
        self.row = None
        self.out: list[int] = []
        self.stats = Stats()
        self.nfu_ops = 0
        self.nfu_latency = 0


def execute(program: ir.IntProgram, nfu, progress=None) -> tuple[list[int], Context]:
    """Run ``program`` on the golden ``nfu``; returns the final words and the context
    (host trace words in ``ctx.out``, statistics in ``ctx.stats``). ``progress(t, ctx)``
    is called after each step."""
    compiled = Compiled(program)
    S = list(program.values)
    ctx = Context()
    compiled.init(S, nfu, ctx)
    for t, row in enumerate(program.obs):
        ctx.row = row
        compiled.step(S, nfu, ctx)
        if progress is not None:
            progress(t, ctx)
    ctx.row = None
    compiled.final(S, nfu, ctx)
    return S, ctx
