"""Closures for the CSR counters, ecall, ebreak, fence, the NFU and illegal words.

CSR instructions need the exact retired-instruction count, which only the run loop
knows (it counts in chunks for speed); they raise ``NeedsInstret`` and the loop calls
back with the count. The NFU instructions call the golden model, which is the single
definition of their semantics and latency.
"""
from __future__ import annotations

from spikekal.engines.iss.machine import COUNTER_CSRS, MASK32, SINK, WRITABLE_CSRS
from spikekal.isa.table import ECALL_EXIT
from spikekal.machine.outcome import Cause, Halt, Illegal

M = MASK32


class NeedsInstret(Exception):
    """Raised by an instruction that must see the retired count; the loop calls
    ``finish(instret) -> next pc`` and then counts the instruction as retired."""

    def __init__(self, finish):
        super().__init__("needs the retired-instruction count")
        self.finish = finish


def illegal(why: Illegal = Illegal.NO_ROW, csr: int = 0):
    """A closure that halts with an illegal instruction (``why``; ``csr``: its CSR number)."""
    def illegal_instruction():
        raise Halt(Cause.ILLEGAL, illegal=why, csr=csr)
    return illegal_instruction


def _csr(m, instr, word, pc):
    """csrrw/csrrs/csrrc and their immediate forms on the counter CSRs.

    csrrs/csrrc with rs1 = x0 (or zimm = 0) do not write; csrrw always does. A write
    to a read-only user counter or any access to another CSR is illegal.
    """
    R, d, n = m.regs, (word >> 7 & 0x1F) or SINK, pc + 4
    csr, source = word >> 20, word >> 15 & 0x1F
    immediate, kind = instr.funct3 & 4, instr.funct3 & 3  # kind 1 write, 2 set, 3 clear
    writes = kind == 1 or source != 0
    if csr not in COUNTER_CSRS:
        return illegal(Illegal.CSR_MISSING, csr)
    if writes and csr not in WRITABLE_CSRS:
        return illegal(Illegal.CSR_READ_ONLY, csr)

    def finish(instret):
        old = m.read_counter(csr, instret)
        if writes:
            value = source if immediate else R[source]
            new = value if kind == 1 else (old | value if kind == 2 else old & ~value & M)
            m.write_counter(csr, new, instret)
        R[d] = old
        return n
    request = NeedsInstret(finish)

    def csr_access():
        raise request
    return csr_access


def _ecall(m, instr, word, pc):
    R = m.regs

    def ecall():
        if R[17] == ECALL_EXIT:
            raise Halt(Cause.ECALL_EXIT, code=R[10])
        raise Halt(Cause.ECALL, value=R[17])
    return ecall


def _ebreak(m, instr, word, pc):
    def ebreak():
        raise Halt(Cause.EBREAK)
    return ebreak


def _fence(m, instr, word, pc):
    n = pc + 4

    def fence():
        return n
    return fence


def nfu_factory(m, instr, word, pc):
    """An NFU instruction through the golden model; its cost comes from the latency."""
    if m.nfu is None:
        return illegal(Illegal.NO_NFU)
    R, d, a, b, n = m.regs, (word >> 7 & 0x1F) or SINK, word >> 15 & 0x1F, word >> 20 & 0x1F, pc + 4
    execute, stall, nfu_extra = m.nfu.execute, m.stall, m.timing.nfu_extra

    def nfu_op():
        result = execute(instr, word, R[a], R[b])
        value, latency = result
        if value is not None:
            R[d] = value
        stall[0] += nfu_extra(latency)
        m.last_nfu = result
        return n
    return nfu_op


FACTORIES = {"csrrw": _csr, "csrrs": _csr, "csrrc": _csr, "csrrwi": _csr, "csrrsi": _csr,
             "csrrci": _csr, "ecall": _ecall, "ebreak": _ebreak, "fence": _fence}
