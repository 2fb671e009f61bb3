"""Execute-stage arithmetic as expression builders: ALU, branch condition.

Functions, not components: they return expression trees that the execute stage
embeds, so the whole stage is one combinational level for Amaranth's simulator.
"""
from amaranth import Mux

from spikekal.hw.core.layouts import AluOp


def select(sel, cases, default=0):
    """A Mux chain choosing ``cases[k]`` when ``sel == k`` (lazily evaluated in pysim)."""
    value = default
    for key, choice in reversed(list(cases.items())):
        value = Mux(sel == key, choice, value)
    return value


def alu(op, a, b):
    """The 32-bit result of ALU operation ``op`` on ``a`` and ``b`` (shifts use b[4:0])."""
    shamt = b[:5]
    return select(op, {
        AluOp.ADD: a + b,
        AluOp.SUB: a - b,
        AluOp.SLL: a << shamt,
        AluOp.SLT: a.as_signed() < b.as_signed(),
        AluOp.SLTU: a < b,
        AluOp.XOR: a ^ b,
        AluOp.SRL: a >> shamt,
        AluOp.SRA: a.as_signed() >> shamt,
        AluOp.OR: a | b,
        AluOp.AND: a & b,
    })[:32]


def branch_taken(funct3, a, b):
    """Whether the B-type condition ``funct3`` holds (beq bne - - blt bge bltu bgeu)."""
    cond = select(funct3[1:], {0: a == b, 2: a.as_signed() < b.as_signed(), 3: a < b})
    return cond ^ funct3[0]
