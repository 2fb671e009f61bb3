"""Closures for conditional branches, jal and jalr (RV32I chapter 2.5).

A target that is not 4-byte aligned raises instruction-address-misaligned on the
branch or jump itself (which then does not retire and writes no register), as the
specification says for a machine without the C extension. Taken branches and jumps
add the timing model's redirect penalty to the stall counter.
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_b, imm_i, imm_j
from spikekal.iss.machine import MASK32, SINK
from spikekal.iss.outcome import Cause, Halt

SIGN = 0x8000_0000
M = MASK32


def _misaligned(target):
    """The halt of a jump or taken branch to ``target``, which is not 4-byte aligned."""
    return Halt(Cause.MISALIGNED_FETCH, addr=target)


def _branch(condition, specialise):
    """A branch factory: ``condition(x, y)`` on unsigned register values decides; the
    closure from ``specialise`` inlines the same test for speed."""

    def factory(m, instr, word, pc):
        R, a, b, n = m.regs, word >> 15 & 0x1F, word >> 20 & 0x1F, pc + 4
        target = (pc + imm_b(word)) & M
        if target & 3:
            def branch_misaligned():
                if condition(R[a], R[b]):
                    raise _misaligned(target)
                return n
            return branch_misaligned
        return specialise(R, a, b, n, target, m.stall, m.timing.branch_taken)
    return factory


def _beq(R, a, b, n, t, stall, x):
    def beq():
        if R[a] == R[b]:
            stall[0] += x
            return t
        return n
    return beq


def _bne(R, a, b, n, t, stall, x):
    def bne():
        if R[a] != R[b]:
            stall[0] += x
            return t
        return n
    return bne


def _blt(R, a, b, n, t, stall, x):
    def blt():
        if (R[a] ^ SIGN) < (R[b] ^ SIGN):
            stall[0] += x
            return t
        return n
    return blt


def _bge(R, a, b, n, t, stall, x):
    def bge():
        if (R[a] ^ SIGN) >= (R[b] ^ SIGN):
            stall[0] += x
            return t
        return n
    return bge


def _bltu(R, a, b, n, t, stall, x):
    def bltu():
        if R[a] < R[b]:
            stall[0] += x
            return t
        return n
    return bltu


def _bgeu(R, a, b, n, t, stall, x):
    def bgeu():
        if R[a] >= R[b]:
            stall[0] += x
            return t
        return n
    return bgeu


CONDITIONS = {
    "beq": (lambda x, y: x == y, _beq),
    "bne": (lambda x, y: x != y, _bne),
    "blt": (lambda x, y: (x ^ SIGN) < (y ^ SIGN), _blt),
    "bge": (lambda x, y: (x ^ SIGN) >= (y ^ SIGN), _bge),
    "bltu": (lambda x, y: x < y, _bltu),
    "bgeu": (lambda x, y: x >= y, _bgeu),
}


def _jal(m, instr, word, pc):
    R, d, n = m.regs, (word >> 7 & 0x1F) or SINK, pc + 4
    target = (pc + imm_j(word)) & M
    stall, x = m.stall, m.timing.static_extra(instr)
    if target & 3:
        def jal_misaligned():
            raise _misaligned(target)
        return jal_misaligned

    def jal():
        R[d] = n
        stall[0] += x
        return target
    return jal


def _jalr(m, instr, word, pc):
    R, d, a, k, n = m.regs, (word >> 7 & 0x1F) or SINK, word >> 15 & 0x1F, imm_i(word), pc + 4
    stall, x = m.stall, m.timing.static_extra(instr)

    def jalr():
        target = (R[a] + k) & 0xFFFF_FFFE
        if target & 2:
            raise _misaligned(target)
        R[d] = n
        stall[0] += x
        return target
    return jalr


FACTORIES = {name: _branch(*pair) for name, pair in CONDITIONS.items()}
FACTORIES.update(jal=_jal, jalr=_jalr)
