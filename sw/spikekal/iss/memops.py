"""Closures for loads and stores (RV32I chapter 2.6).

The common case, an aligned access inside RAM, is one typed-memoryview index; the
RAM offset is computed as ``(address - RAM_BASE) mod 2^32`` so one unsigned compare
checks both ends. Everything else (the host device, misalignment, bus errors) goes
to ``Machine.load_slow`` / ``store_slow``. Stores to a word some translation depends
on invalidate it, so self-modifying code runs correctly.
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_i, imm_s
from spikekal.iss.machine import MASK32, RAM_BASE, SINK

M = MASK32


def _load_parts(m, word, pc):
    """What a load closure captures: regs, rd slot, rs1, imm - RAM_BASE (so that
    ``(rs1 + k) mod 2^32`` is the RAM offset), RAM size, next pc, stall cell, its
    load-use penalty and the slow path."""
    return (m.regs, (word >> 7 & 0x1F) or SINK, word >> 15 & 0x1F,
            (imm_i(word) - RAM_BASE) & M, m.ram_size, pc + 4, m.stall,
            m.timing.load_extra(word, m.fetch(pc + 4)), m.load_slow)


def _lb(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.s8

    def lb():
        o = (R[a] + k) & M
        if o < size:
            R[d] = mem[o] & M
        else:
            R[d] = slow((o + RAM_BASE) & M, 1)
        if lu:
            stall[0] += lu
        return n
    return lb


def _lbu(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.ram

    def lbu():
        o = (R[a] + k) & M
        if o < size:
            R[d] = mem[o]
        else:
            R[d] = slow((o + RAM_BASE) & M, 1)
        if lu:
            stall[0] += lu
        return n
    return lbu


def _lh(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.s16

    def lh():
        o = (R[a] + k) & M
        if o < size and not o & 1:
            R[d] = mem[o >> 1] & M
        else:
            R[d] = slow((o + RAM_BASE) & M, 2)
        if lu:
            stall[0] += lu
        return n
    return lh


def _lhu(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.u16

    def lhu():
        o = (R[a] + k) & M
        if o < size and not o & 1:
            R[d] = mem[o >> 1]
        else:
            R[d] = slow((o + RAM_BASE) & M, 2)
        if lu:
            stall[0] += lu
        return n
    return lhu


def _lw(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.u32

    def lw():
        o = (R[a] + k) & M
        if o < size and not o & 3:
            R[d] = mem[o >> 2]
        else:
            R[d] = slow((o + RAM_BASE) & M, 4)
        if lu:
            stall[0] += lu
        return n
    return lw


def _store_parts(m, word, pc):
    """What a store closure captures: regs, rs1, rs2, imm - RAM_BASE, RAM size, next pc,
    the watched-word map, the invalidation hook and the slow path."""
    return (m.regs, word >> 15 & 0x1F, word >> 20 & 0x1F, (imm_s(word) - RAM_BASE) & M,
            m.ram_size, pc + 4, m.watched, m.invalidate, m.store_slow)


def _sb(m, instr, word, pc):
    R, a, b, k, size, n, watched, invalidate, slow = _store_parts(m, word, pc)
    mem = m.ram

    def sb():
        o = (R[a] + k) & M
        if o < size:
            mem[o] = R[b] & 0xFF
            if watched[o >> 2]:
                invalidate(o)
        else:
            slow((o + RAM_BASE) & M, 1, R[b] & 0xFF)
        return n
    return sb


def _sh(m, instr, word, pc):
    R, a, b, k, size, n, watched, invalidate, slow = _store_parts(m, word, pc)
    mem = m.u16

    def sh():
        o = (R[a] + k) & M
        if o < size and not o & 1:
            mem[o >> 1] = R[b] & 0xFFFF
            if watched[o >> 2]:
                invalidate(o)
        else:
            slow((o + RAM_BASE) & M, 2, R[b] & 0xFFFF)
        return n
    return sh


def _sw(m, instr, word, pc):
    R, a, b, k, size, n, watched, invalidate, slow = _store_parts(m, word, pc)
    mem = m.u32

    def sw():
        o = (R[a] + k) & M
        if o < size and not o & 3:
            mem[o >> 2] = R[b]
            if watched[o >> 2]:
                invalidate(o)
        else:
            slow((o + RAM_BASE) & M, 4, R[b])
        return n
    return sw


FACTORIES = {"lb": _lb, "lbu": _lbu, "lh": _lh, "lhu": _lhu, "lw": _lw,
             "sb": _sb, "sh": _sh, "sw": _sw}
