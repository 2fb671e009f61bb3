"""Closures for the integer ALU (RV32I register/immediate ops, lui, auipc) and RV32M.

Each row below is one instruction's body: the value written to rd, from ``R[a]`` and
``R[b]`` (rs1, rs2) or ``R[a]`` and ``k`` (the immediate as the row prepares it);
``spikekal.engines.iss.template`` wraps it in its family's prologue and makes the factory
``(machine, instr, word, pc)`` of a closure that executes the row (its table
``summary`` states the operation) and returns the next pc. Registers hold unsigned
32-bit values; ``x ^ SIGN`` maps signed order onto unsigned order and
``(x ^ SIGN) - SIGN`` gives the signed value. Writes to x0 go to the sink slot.
Semantics: RISC-V unprivileged spec, chapters 2 (RV32I) and 13 (M).
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_i, imm_u
from spikekal.engines.iss.machine import MASK32, SINK
from spikekal.engines.iss.template import generate

SIGN = 0x8000_0000
M = MASK32

# rd = value of rs1 and rs2
_REGISTER = """
def $factory(m, instr, word, pc):
    R, d, a, b, n = m.regs, $RD, $RS1, $RS2, pc + 4

    def $closure():
        R[d] = $value
        return n
    return $closure
"""

# rd = value of rs1 and the immediate k (prepared once, at translation)
_IMMEDIATE = """
def $factory(m, instr, word, pc):
    R, d, a, k, n = m.regs, $RD, $RS1, $imm, pc + 4

    def $closure():
        R[d] = $value
        return n
    return $closure
"""

# rd = value of rs1 and rs2, and the timing model's extra cycles (M extension)
_MULTIPLY_DIVIDE = """
def $factory(m, instr, word, pc):
    R, d, a, b, n = m.regs, $RD, $RS1, $RS2, pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def $closure():
        R[d] = $value
        stall[0] += x
        return n
    return $closure
"""

REGISTER = {
    "add": "(R[a] + R[b]) & M",
    "sub": "(R[a] - R[b]) & M",
    "sll": "(R[a] << (R[b] & 31)) & M",
    "slt": "1 if (R[a] ^ SIGN) < (R[b] ^ SIGN) else 0",
    "sltu": "1 if R[a] < R[b] else 0",
    "xor": "R[a] ^ R[b]",
    "srl": "R[a] >> (R[b] & 31)",
    "sra": "(((R[a] ^ SIGN) - SIGN) >> (R[b] & 31)) & M",
    "or": "R[a] | R[b]",
    "and": "R[a] & R[b]",
}

IMMEDIATE = {  # mnemonic: (value, immediate k)
    "addi": ("(R[a] + k) & M", "imm_i(word)"),
    "slti": ("1 if (R[a] ^ SIGN) < k else 0", "(imm_i(word) & M) ^ SIGN"),
    "sltiu": ("1 if R[a] < k else 0", "imm_i(word) & M"),
    "xori": ("R[a] ^ k", "imm_i(word) & M"),
    "ori": ("R[a] | k", "imm_i(word) & M"),
    "andi": ("R[a] & k", "imm_i(word) & M"),
    "slli": ("(R[a] << k) & M", "word >> 20 & 0x1F"),
    "srli": ("R[a] >> k", "word >> 20 & 0x1F"),
    "srai": ("(((R[a] ^ SIGN) - SIGN) >> k) & M", "word >> 20 & 0x1F"),
    "lui": ("k", "imm_u(word) << 12"),
    "auipc": ("k", "(pc + (imm_u(word) << 12)) & M"),
}

MULTIPLY_DIVIDE = {
    "mul": "(R[a] * R[b]) & M",
    "mulh": "(((R[a] ^ SIGN) - SIGN) * ((R[b] ^ SIGN) - SIGN) >> 32) & M",
    "mulhsu": "(((R[a] ^ SIGN) - SIGN) * R[b] >> 32) & M",
    "mulhu": "R[a] * R[b] >> 32",
    "div": "signed_divide(R[a], R[b])[0]",
    "rem": "signed_divide(R[a], R[b])[1]",
    "divu": "R[a] // R[b] if R[b] else M",
    "remu": "R[a] % R[b] if R[b] else R[a]",
}


def signed_divide(x: int, y: int) -> tuple[int, int]:
    """Quotient and remainder of signed 32-bit ``x / y`` per the M spec, as uint32.

    Rounds towards zero; y = 0 gives (-1, x); -2^31 / -1 overflows to (-2^31, 0).
    """
    if y == 0:
        return M, x
    sx, sy = (x ^ SIGN) - SIGN, (y ^ SIGN) - SIGN
    q = abs(sx) // abs(sy)
    r = abs(sx) - q * abs(sy)
    if (sx < 0) != (sy < 0):
        q = -q
    if sx < 0:
        r = -r
    return q & M, r & M


# what the generated code refers to
_NAMES = dict(M=M, SIGN=SIGN, SINK=SINK, imm_i=imm_i, imm_u=imm_u, signed_divide=signed_divide)

FACTORIES = {
    **generate(_REGISTER, {op: {"value": v} for op, v in REGISTER.items()}, _NAMES, __name__),
    **generate(_IMMEDIATE, {op: {"value": v, "imm": k} for op, (v, k) in IMMEDIATE.items()},
               _NAMES, __name__),
    **generate(_MULTIPLY_DIVIDE, {op: {"value": v} for op, v in MULTIPLY_DIVIDE.items()},
               _NAMES, __name__),
}
