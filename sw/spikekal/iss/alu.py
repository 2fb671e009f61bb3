"""Closures for the integer ALU (RV32I register/immediate ops, lui, auipc) and RV32M.

Each factory ``_<mnemonic>`` takes ``(machine, instr, word, pc)`` and returns a
closure with no arguments that executes that table row (its ``summary`` states the
operation) and returns the next pc. Registers hold
unsigned 32-bit values; ``x ^ SIGN`` maps signed order onto unsigned order and
``(x ^ SIGN) - SIGN`` gives the signed value. Writes to x0 go to the sink slot.
Semantics: RISC-V unprivileged spec, chapters 2 (RV32I) and 13 (M).
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_i, imm_u
from spikekal.iss.machine import MASK32, SINK

SIGN = 0x8000_0000
M = MASK32


def _rd(word):
    """The register slot an instruction writes: rd, or the sink for x0."""
    return (word >> 7 & 0x1F) or SINK


def _rs1(word):
    """Source register 1 (bits 19:15)."""
    return word >> 15 & 0x1F


def _rs2(word):
    """Source register 2 or the shift amount (bits 24:20)."""
    return word >> 20 & 0x1F


# -- register-register -------------------------------------------------------------------

def _add(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def add():
        R[d] = (R[a] + R[b]) & M
        return n
    return add


def _sub(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def sub():
        R[d] = (R[a] - R[b]) & M
        return n
    return sub


def _sll(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def sll():
        R[d] = (R[a] << (R[b] & 31)) & M
        return n
    return sll


def _slt(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def slt():
        R[d] = 1 if (R[a] ^ SIGN) < (R[b] ^ SIGN) else 0
        return n
    return slt


def _sltu(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def sltu():
        R[d] = 1 if R[a] < R[b] else 0
        return n
    return sltu


def _xor(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def xor():
        R[d] = R[a] ^ R[b]
        return n
    return xor


def _srl(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def srl():
        R[d] = R[a] >> (R[b] & 31)
        return n
    return srl


def _sra(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def sra():
        R[d] = (((R[a] ^ SIGN) - SIGN) >> (R[b] & 31)) & M
        return n
    return sra


def _or(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def or_():
        R[d] = R[a] | R[b]
        return n
    return or_


def _and(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def and_():
        R[d] = R[a] & R[b]
        return n
    return and_


# -- register-immediate --------------------------------------------------------------------

def _addi(m, instr, word, pc):
    R, d, a, k, n = m.regs, _rd(word), _rs1(word), imm_i(word), pc + 4

    def addi():
        R[d] = (R[a] + k) & M
        return n
    return addi


def _slti(m, instr, word, pc):
    R, d, a, n = m.regs, _rd(word), _rs1(word), pc + 4
    k = (imm_i(word) & M) ^ SIGN

    def slti():
        R[d] = 1 if (R[a] ^ SIGN) < k else 0
        return n
    return slti


def _sltiu(m, instr, word, pc):
    R, d, a, k, n = m.regs, _rd(word), _rs1(word), imm_i(word) & M, pc + 4

    def sltiu():
        R[d] = 1 if R[a] < k else 0
        return n
    return sltiu


def _xori(m, instr, word, pc):
    R, d, a, k, n = m.regs, _rd(word), _rs1(word), imm_i(word) & M, pc + 4

    def xori():
        R[d] = R[a] ^ k
        return n
    return xori


def _ori(m, instr, word, pc):
    R, d, a, k, n = m.regs, _rd(word), _rs1(word), imm_i(word) & M, pc + 4

    def ori():
        R[d] = R[a] | k
        return n
    return ori


def _andi(m, instr, word, pc):
    R, d, a, k, n = m.regs, _rd(word), _rs1(word), imm_i(word) & M, pc + 4

    def andi():
        R[d] = R[a] & k
        return n
    return andi


def _slli(m, instr, word, pc):
    R, d, a, s, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def slli():
        R[d] = (R[a] << s) & M
        return n
    return slli


def _srli(m, instr, word, pc):
    R, d, a, s, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def srli():
        R[d] = R[a] >> s
        return n
    return srli


def _srai(m, instr, word, pc):
    R, d, a, s, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4

    def srai():
        R[d] = (((R[a] ^ SIGN) - SIGN) >> s) & M
        return n
    return srai


def _lui(m, instr, word, pc):
    R, d, v, n = m.regs, _rd(word), imm_u(word) << 12, pc + 4

    def lui():
        R[d] = v
        return n
    return lui


def _auipc(m, instr, word, pc):
    R, d, v, n = m.regs, _rd(word), (pc + (imm_u(word) << 12)) & M, pc + 4

    def auipc():
        R[d] = v
        return n
    return auipc


# -- M extension (the timing model's extra cycles are added to the stall counter) ----------

def _mul(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def mul():
        R[d] = (R[a] * R[b]) & M
        stall[0] += x
        return n
    return mul


def _mulh(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def mulh():
        R[d] = (((R[a] ^ SIGN) - SIGN) * ((R[b] ^ SIGN) - SIGN) >> 32) & M
        stall[0] += x
        return n
    return mulh


def _mulhsu(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def mulhsu():
        R[d] = (((R[a] ^ SIGN) - SIGN) * R[b] >> 32) & M
        stall[0] += x
        return n
    return mulhsu


def _mulhu(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def mulhu():
        R[d] = R[a] * R[b] >> 32
        stall[0] += x
        return n
    return mulhu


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


def _div(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def div():
        R[d] = signed_divide(R[a], R[b])[0]
        stall[0] += x
        return n
    return div


def _rem(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def rem():
        R[d] = signed_divide(R[a], R[b])[1]
        stall[0] += x
        return n
    return rem


def _divu(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def divu():
        y = R[b]
        R[d] = R[a] // y if y else M
        stall[0] += x
        return n
    return divu


def _remu(m, instr, word, pc):
    R, d, a, b, n = m.regs, _rd(word), _rs1(word), _rs2(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def remu():
        y = R[b]
        R[d] = R[a] % y if y else R[a]
        stall[0] += x
        return n
    return remu


FACTORIES = {
    "add": _add, "sub": _sub, "sll": _sll, "slt": _slt, "sltu": _sltu, "xor": _xor,
    "srl": _srl, "sra": _sra, "or": _or, "and": _and,
    "addi": _addi, "slti": _slti, "sltiu": _sltiu, "xori": _xori, "ori": _ori, "andi": _andi,
    "slli": _slli, "srli": _srli, "srai": _srai, "lui": _lui, "auipc": _auipc,
    "mul": _mul, "mulh": _mulh, "mulhsu": _mulhsu, "mulhu": _mulhu,
    "div": _div, "divu": _divu, "rem": _rem, "remu": _remu,
}
