"""Execute-stage arithmetic as expression builders: ALU, branch condition.

Functions, not components: they return expression trees that the execute stage
embeds, so the whole stage is one combinational level for Amaranth's simulator.

One carry chain serves ADD, SUB, SLT and SLTU (``add_or_subtract``, the comparisons
from its carry and sign), one right shifter all three shifts (SLL shifts the reversed
operand right), and the branch condition takes both its orderings from one subtraction:
each shared chain is one adder or barrel shifter fewer in LUTs on either FPGA family.
"""
from amaranth import Cat, Mux

from spikekal.hw.core.layouts import AluOp


def select(sel, cases, default=0):
    """A Mux chain choosing ``cases[k]`` when ``sel == k`` (lazily evaluated in pysim)."""
    value = default
    for key, choice in reversed(list(cases.items())):
        value = Mux(sel == key, choice, value)
    return value


def add_or_subtract(a, b, subtract):
    """``(a + b or a - b, carry out)`` on 32 bits from one adder: a - b is a + ~b + 1,
    the 1 entering as the carry out of a bit below bit 0 (both operands' low bit
    ``subtract``). The carry out of a - b is 1 when a >= b unsigned."""
    b_in = Mux(subtract, ~b, b)
    total = Cat(subtract, a) + Cat(subtract, b_in)      # 34 bits
    return total[1:33], total[33]


def less_than(a, b, difference, carry):
    """(signed a < b, unsigned a < b) from ``a - b``'s ``difference`` and ``carry`` out."""
    signed = Mux(a[31] == b[31], difference[31], a[31])
    return signed, ~carry


def shifter(op, a, shamt):
    """The one right shifter of SLL, SRL and SRA: ``a`` (reversed for SLL) shifted right
    by ``shamt``, filled with ``a``'s sign for SRA. ``alu`` reverses SLL's result back;
    the caller holds this value in a signal first, because Amaranth's simulator copies
    an expression into each of a reversal's 32 slices."""
    left = op == AluOp.SLL
    source = Mux(left, a[::-1], a)
    fill = (op == AluOp.SRA) & a[31]
    return (Cat(source, fill).as_signed() >> shamt)[:32]


def alu(op, a, b, shifted):
    """The 32-bit result of ALU operation ``op`` on ``a`` and ``b``; ``shifted`` is a
    signal holding ``shifter(op, a, b[:5])``."""
    subtract = (op == AluOp.SUB) | (op == AluOp.SLT) | (op == AluOp.SLTU)
    total, carry = add_or_subtract(a, b, subtract)
    signed_less, unsigned_less = less_than(a, b, total, carry)
    is_shift = (op == AluOp.SLL) | (op == AluOp.SRL) | (op == AluOp.SRA)
    return Mux((op == AluOp.ADD) | (op == AluOp.SUB), total,
               Mux(is_shift, Mux(op == AluOp.SLL, shifted[::-1], shifted),
                   select(op, {
                       AluOp.SLT: signed_less,
                       AluOp.SLTU: unsigned_less,
                       AluOp.XOR: a ^ b,
                       AluOp.OR: a | b,
                       AluOp.AND: a & b,
                   })))[:32]


def branch_taken(funct3, a, b):
    """Whether the B-type condition ``funct3`` holds (beq bne - - blt bge bltu bgeu)."""
    difference, carry = add_or_subtract(a, b, 1)
    signed_less, unsigned_less = less_than(a, b, difference, carry)
    cond = select(funct3[1:], {0: a == b, 2: signed_less, 3: unsigned_less})
    return cond ^ funct3[0]
