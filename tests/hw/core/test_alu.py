"""The ALU and branch condition expressions against the RISC-V specification's definitions.

The ALU shares one carry chain between ADD, SUB, SLT and SLTU and one right shifter
between the three shifts, and the branch condition takes both orderings from one
subtraction; each sharing is a place for a sign or carry slip. Expected values are the
unprivileged specification's (RV32I, chapter 2: "Integer Computational Instructions" and
"Conditional Branches") as Python integers, on corner operands (signs, the extremes,
shift amounts 0, 1, 31 and above 31) and on seeded random ones.
"""
import random

from amaranth import Module, Signal
from amaranth.sim import Simulator

from spikekal.hw.core.alu import alu, branch_taken, shifter
from spikekal.hw.core.layouts import AluOp
from tests.support.bits import M32, signed32

SEED = 20261224
CORNERS = [0, 1, 2, 31, 32, 33, 0x7FFF_FFFF, 0x8000_0000, 0x8000_0001, M32, M32 - 1,
           0x1234_5678, 0xFFFF_FFE0]


def expected(op, a, b):
    shamt = b & 31
    return {
        AluOp.ADD: (a + b) & M32,
        AluOp.SUB: (a - b) & M32,
        AluOp.SLL: (a << shamt) & M32,
        AluOp.SLT: int(signed32(a) < signed32(b)),
        AluOp.SLTU: int(a < b),
        AluOp.XOR: a ^ b,
        AluOp.SRL: a >> shamt,
        AluOp.SRA: (signed32(a) >> shamt) & M32,
        AluOp.OR: a | b,
        AluOp.AND: a & b,
    }[op]


BRANCHES = {0: lambda a, b: a == b, 1: lambda a, b: a != b,            # beq bne
            4: lambda a, b: signed32(a) < signed32(b),                 # blt
            5: lambda a, b: signed32(a) >= signed32(b),                # bge
            6: lambda a, b: a < b, 7: lambda a, b: a >= b}             # bltu bgeu


def test_alu_and_branch_condition_follow_the_specification():
    rng = random.Random(SEED)
    pairs = [(a, b) for a in CORNERS for b in CORNERS]
    pairs += [(rng.getrandbits(32), rng.getrandbits(32)) for _ in range(300)]
    a, b, op, funct3 = Signal(32), Signal(32), Signal(AluOp), Signal(3)
    result, taken, shifted = Signal(32), Signal(), Signal(32)
    m = Module()
    m.d.comb += [shifted.eq(shifter(op, a, b[:5])), result.eq(alu(op, a, b, shifted)),
                 taken.eq(branch_taken(funct3, a, b))]

    async def bench(ctx):
        for x, y in pairs:
            ctx.set(a, x)
            ctx.set(b, y)
            for one in AluOp:
                ctx.set(op, one)
                assert ctx.get(result) == expected(one, x, y), \
                    f"{one.name} {x:#x}, {y:#x} (seed {SEED})"
            for f3, holds in BRANCHES.items():
                ctx.set(funct3, f3)
                assert ctx.get(taken) == holds(x, y), f"funct3 {f3} {x:#x}, {y:#x} (seed {SEED})"

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()
