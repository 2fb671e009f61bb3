"""Closures for conditional branches, jal and jalr (RV32I chapter 2.5).

The branches are generated (``spikekal.engines.iss.template``) from their conditions below; a
target that is not 4-byte aligned raises instruction-address-misaligned on the
branch or jump itself (which then does not retire and writes no register), as the
specification says for a machine without the C extension. Taken branches and jumps
add the timing model's redirect penalty to the stall counter.
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_b, imm_i, imm_j
from spikekal.engines.iss.machine import MASK32, SINK
from spikekal.machine.outcome import Cause, Halt
from spikekal.engines.iss.template import generate

SIGN = 0x8000_0000
M = MASK32


def _misaligned(target):
    """The halt of a jump or taken branch to ``target``, which is not 4-byte aligned."""
    return Halt(Cause.MISALIGNED_FETCH, addr=target)


# A conditional branch: taken when ``condition`` holds on rs1 and rs2 (unsigned values).
# A misaligned target gets a closure that halts when the branch is taken.
_BRANCH = """
def $factory(m, instr, word, pc):
    R, a, b, n = m.regs, $RS1, $RS2, pc + 4
    t = (pc + imm_b(word)) & M
    if t & 3:
        def ${closure}_misaligned():
            if $condition:
                raise _misaligned(t)
            return n
        return ${closure}_misaligned
    stall, x = m.stall, m.timing.branch_taken

    def $closure():
        if $condition:
            stall[0] += x
            return t
        return n
    return $closure
"""

CONDITIONS = {
    "beq": "R[a] == R[b]",
    "bne": "R[a] != R[b]",
    "blt": "(R[a] ^ SIGN) < (R[b] ^ SIGN)",
    "bge": "(R[a] ^ SIGN) >= (R[b] ^ SIGN)",
    "bltu": "R[a] < R[b]",
    "bgeu": "R[a] >= R[b]",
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


FACTORIES = generate(_BRANCH, {op: {"condition": c} for op, c in CONDITIONS.items()},
                     dict(M=M, SIGN=SIGN, imm_b=imm_b, _misaligned=_misaligned), __name__)
FACTORIES.update(jal=_jal, jalr=_jalr)
