"""The code generator against the golden executor, one operation at a time, on edge
values: every Dot shape the lowering distinguishes (copies, sums of +-1 terms, exact
multiples of 2^shift, products, bases, constants, run-time shifts, left shifts),
clamps, comparisons, absolute values and selects, with operands at INT32_MIN,
INT32_MAX, 0, +-1 and random words. A second model: ``spikekal.models.fixedpoint.executor``
defines the semantics, the ISS runs the emitted instructions.

Randomised with fixed seeds; a failure names the seed and the operation.
"""
import random

import pytest

from spikekal.compiler.build import compile_program
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.builder import Builder
from spikekal.models.fixedpoint.executor import execute
from spikekal.engines.iss import Machine, run
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel

EDGES = (ir.INT32_MIN, ir.INT32_MIN + 1, -(1 << 30), -65536, -2, -1, 0, 1, 2, 3, 65535,
         1 << 30, ir.INT32_MAX - 1, ir.INT32_MAX)
OPS_PER_PROGRAM = 150


def _word(rng: random.Random) -> int:
    pick = rng.random()
    if pick < 0.4:
        return rng.choice(EDGES)
    if pick < 0.7:
        return rng.randint(-(1 << 16), 1 << 16)
    return rng.randint(ir.INT32_MIN, ir.INT32_MAX)


def _coefficient(rng: random.Random, shift: int) -> int:
    """Constants of the shapes the lowering treats apart."""
    kind = rng.randrange(6)
    sign = rng.choice((1, -1))
    if kind == 0:
        return sign
    if kind == 1:
        return sign << rng.randint(1, 30)
    if kind == 2 and 0 < shift < 31:          # an exact multiple of 2^shift
        return max(min(sign * rng.randint(1, 7) << shift, ir.INT32_MAX), ir.INT32_MIN)
    if kind == 3:
        return sign * rng.randint(2, 1000)
    return _word(rng) or 1


def _dot(b: Builder, rng: random.Random, words, dst):
    shift = rng.choice((0, 0, rng.randint(1, 31), rng.randint(1, 31), rng.randint(32, 62),
                        rng.randint(-33, -1)))
    terms = []
    for _ in range(rng.choice((0, 1, 1, 2, 2, 3, 4))):
        kind = rng.random()
        if kind < 0.3:
            t = (rng.choice(words), rng.choice(words))
        elif kind < 0.95:
            t = (rng.choice(words), _coefficient(rng, shift))
        else:
            t = (_word(rng), _coefficient(rng, shift))
        terms.append(t + (-1,) if rng.random() < 0.3 else t)
    base = rng.choice(words) if shift >= 0 and rng.random() < 0.3 else None
    shift_var = None
    if base is None and rng.random() < 0.15:
        shift_var = rng.choice(words[-4:])        # the run-time shifts below
    return b.dot(dst, terms, shift, base=base, shift_var=shift_var)


def _sum_of_words(b: Builder, rng: random.Random, words, dst):
    """The shapes written as sums of words: a copy, -a, a + k, a +- b, and a word plus a
    scaled one (``x + dt v``), each at a fixed shift with coefficients 2^shift."""
    s = rng.choice((0, rng.randint(1, 30)))
    one = 1 << s
    a, c = rng.choice(words[:24]), rng.choice(words[:24])
    sign = rng.choice((1, -1))
    shape = rng.randrange(5)
    if shape == 0:
        terms = [(a, sign * one)]
    elif shape == 1:
        k = rng.choice((1, -1, 2047, -2048, 2048, 70000, -70000, ir.INT32_MAX, ir.INT32_MIN))
        terms = [(a, one), (k, one) if abs(k) * one <= ir.INT32_MAX else (one, k)]
    elif shape == 2:
        terms = [(a, one), (c, sign * one)][::rng.choice((1, -1))]
    elif shape == 3 and s:
        terms = [(a, sign * one), (c, rng.choice((1, -1)) * rng.randint(1, one - 1))]
    else:
        return b.dot(dst, [(c, rng.randint(-one, one) or 1)], s, base=a)
    return b.dot(dst, terms, s)


def _other(b: Builder, rng: random.Random, words, dst):
    kind = rng.randrange(4)
    a, c, d = (rng.choice(words + [_word(rng)]) for _ in range(3))
    if kind == 0:
        return b.clamp(dst, a, c, d)       # lo > hi included: min(max(a, lo), hi)
    if kind == 1:
        return b.compare(dst, rng.choice(words), rng.choice(ir.RELATIONS), c)
    if kind == 2:
        return b.abs(dst, rng.choice(words))
    return b.select(dst, rng.choice(words), a, c)


def _program(seed: int):
    rng = random.Random(seed)
    p = ir.IntProgram(quantities={"q": 0})
    b = Builder(p)
    words = [b.var(f"w{i}", "q", _word(rng)) for i in range(24)]
    words += [b.var(f"s{i}", "q", rng.randint(-40, 70)) for i in range(4)]
    ops = []
    with b.block(p.step):
        for i in range(OPS_PER_PROGRAM):
            dst = b.var(f"r{i}", "q")
            pick = rng.random()
            (_dot if pick < 0.5 else _sum_of_words if pick < 0.8 else _other)(b, rng, words, dst)
            ops.append(p.step[-1])
            b.emit(dst)
    p.steps, p.obs = 1, [[]]
    return p, ops


def _machine_words(program) -> list[int]:
    fw = compile_program(program)
    machine = Machine(DEFAULT_RAM_SIZE, nfu=NFUModel(NFUConfig()))
    machine.load(fw.entry, fw.segments)
    outcome = run(machine, 10_000_000)
    assert outcome.reason == "exit" and outcome.code == 0, outcome
    return list(machine.host_trace)


@pytest.mark.parametrize("seed", range(12))
def test_every_operation_equals_the_golden_executor(seed):
    program, ops = _program(seed)
    _, ctx = execute(program, NFUModel(NFUConfig()))
    expected = [w & 0xFFFFFFFF for w in ctx.out]
    got = _machine_words(program)
    assert len(got) >= len(expected), f"seed {seed}: {len(got)} words, {len(expected)} expected"
    for i, (want, have) in enumerate(zip(expected, got[:len(expected)], strict=True)):
        assert want == have, (f"seed {seed}, operation {i}: {ops[i]}\n"
                              f"operands {[program.values[v.index] for v in _vars(ops[i])]}\n"
                              f"golden {want:#010x}, machine {have:#010x}")


def _vars(op) -> list[ir.Var]:
    found = []
    for value in vars(op).values():
        items = value if isinstance(value, tuple) else (value,)
        for item in items:
            for v in (item if isinstance(item, tuple) else (item,)):
                if isinstance(v, ir.Var) and v not in found and v is not getattr(op, "dst", None):
                    found.append(v)
    return found


def test_variables_in_every_bank():
    # 4600 words: the operands and results spread over all nine bank registers
    from spikekal.compiler.codegen import BANK_WORDS, BANKS

    rng = random.Random(99)
    p = ir.IntProgram(quantities={"q": 0})
    b = Builder(p)
    words = [b.var(f"w{i}", "q", _word(rng)) for i in range(BANK_WORDS * len(BANKS) - 8)]
    with b.block(p.step):
        for i in range(0, len(words) - 2, 97):
            dst = words[(i + 50 * BANK_WORDS // 7) % len(words)]
            b.dot(dst, [(words[i], words[i + 1]), (words[-1 - i], 3)], 5)
            b.emit(dst)
    p.steps, p.obs = 1, [[]]
    _, ctx = execute(p, NFUModel(NFUConfig()))
    assert _machine_words(p)[:len(ctx.out)] == [w & 0xFFFFFFFF for w in ctx.out]
    with pytest.raises(ValueError, match="more than the 4608"):
        b.var("one_too_many", "q")
        for _ in range(8):
            b.var("more", "q")
        compile_program(p)
