"""Closures for loads and stores (RV32I chapter 2.6), generated from the rows below
(``spikekal.engines.iss.template``).

The common case, an aligned access inside RAM, is one typed-memoryview index; the
RAM offset is computed as ``(address - RAM_BASE) mod 2^32`` so one unsigned compare
checks both ends. Everything else (the host device, misalignment, bus errors) goes
to ``Machine.load_slow`` / ``store_slow``. Stores to a word some translation depends
on invalidate it, so self-modifying code runs correctly.
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_i, imm_s
from spikekal.engines.iss.machine import MASK32, SINK
from spikekal.machine.memory_map import RAM_BASE
from spikekal.engines.iss.template import generate

M = MASK32


def _load_parts(m, word, pc):
    """What a load closure captures: regs, rd slot, rs1, imm - RAM_BASE (so that
    ``(rs1 + k) mod 2^32`` is the RAM offset), RAM size, next pc, stall cell, its
    load-use penalty and the slow path."""
    return (m.regs, (word >> 7 & 0x1F) or SINK, word >> 15 & 0x1F,
            (imm_i(word) - RAM_BASE) & M, m.ram_size, pc + 4, m.stall,
            m.timing.load_extra(word, m.fetch(pc + 4)), m.load_slow)


# A load of ``width`` bytes through the RAM view ``view`` (signed views keep the sign:
# ``& M`` makes it the unsigned register value).
_LOAD = """
def $factory(m, instr, word, pc):
    R, d, a, k, size, n, stall, lu, slow = _load_parts(m, word, pc)
    mem = m.$view

    def $closure():
        o = (R[a] + k) & M
        if o < size$aligned:
            R[d] = mem[o$index]$unsigned
        else:
            R[d] = slow((o + RAM_BASE) & M, $width)
        if lu:
            stall[0] += lu
        return n
    return $closure
"""

LOADS = {"lb": ("s8", 1), "lbu": ("ram", 1), "lh": ("s16", 2), "lhu": ("u16", 2),
         "lw": ("u32", 4)}


def _store_parts(m, word, pc):
    """What a store closure captures: regs, rs1, rs2, imm - RAM_BASE, RAM size, next pc,
    the watched-word map, the invalidation hook and the slow path."""
    return (m.regs, word >> 15 & 0x1F, word >> 20 & 0x1F, (imm_s(word) - RAM_BASE) & M,
            m.ram_size, pc + 4, m.watched, m.invalidate, m.store_slow)


# A store of the low ``width`` bytes of rs2 through the RAM view ``view``.
_STORE = """
def $factory(m, instr, word, pc):
    R, a, b, k, size, n, watched, invalidate, slow = _store_parts(m, word, pc)
    mem = m.$view

    def $closure():
        o = (R[a] + k) & M
        if o < size$aligned:
            mem[o$index] = R[b]$low
            if watched[o >> 2]:
                invalidate(o)
        else:
            slow((o + RAM_BASE) & M, $width, R[b]$low)
        return n
    return $closure
"""

STORES = {"sb": ("ram", 1), "sh": ("u16", 2), "sw": ("u32", 4)}


def _access(view: str, width: int) -> dict[str, str]:
    """The template fields of an access of ``width`` bytes through ``view``: the alignment
    test, the view index, the low bytes of a stored value, the sign handling of a load."""
    shift = width.bit_length() - 1
    return {"view": view, "width": str(width),
            "aligned": f" and not o & {width - 1}" if width > 1 else "",
            "index": f" >> {shift}" if shift else "",
            "low": f" & {(1 << 8 * width) - 1:#x}" if width < 4 else "",
            "unsigned": " & M" if view.startswith("s") else ""}


_NAMES = dict(M=M, RAM_BASE=RAM_BASE, _load_parts=_load_parts, _store_parts=_store_parts)

FACTORIES = {
    **generate(_LOAD, {op: _access(*row) for op, row in LOADS.items()}, _NAMES, __name__),
    **generate(_STORE, {op: _access(*row) for op, row in STORES.items()}, _NAMES, __name__),
}
