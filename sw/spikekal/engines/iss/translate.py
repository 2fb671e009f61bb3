"""Instruction words to closures: decode once per pc, then run the closure every time.

``translate`` decodes the word at a pc with the single-source table, picks the
factory of its row and caches the closure in ``machine.code``; it marks the RAM words
the closure depends on so that a store there drops it (see ``Machine.invalidate``).
"""
from __future__ import annotations

from spikekal.isa.table import INSTRUCTIONS, decode
from spikekal.engines.iss import alu, control, memops, system
from spikekal.machine.memory_map import RAM_BASE
from spikekal.machine.outcome import Cause, Halt

FACTORIES = {**alu.FACTORIES, **memops.FACTORIES, **control.FACTORIES, **system.FACTORIES}


def missing_factories() -> list[str]:
    """Table rows (other than NFU rows, which share one factory) the ISS cannot execute."""
    return [i.name for i in INSTRUCTIONS if i.unit != "nfu" and i.name not in FACTORIES]


def _fetch_fault(pc: int):
    """A closure for a pc that cannot be fetched: misaligned or outside RAM."""
    halt = Halt(Cause.MISALIGNED_PC if pc & 3 else Cause.BUS_ERROR_FETCH, addr=pc)

    def fetch_fault():
        raise halt
    return fetch_fault


def translate(m, pc: int):
    """The closure for the instruction at ``pc`` (decoded now and cached)."""
    word = m.fetch(pc)
    if word is None:
        closure = _fetch_fault(pc)
    else:
        instr = decode(word)
        index = (pc - RAM_BASE) >> 2
        m.watched[index] = 1
        if instr is None:
            closure = system.illegal()
        elif instr.unit == "nfu":
            closure = system.nfu_factory(m, instr, word, pc)
        else:
            closure = FACTORIES[instr.name](m, instr, word, pc)
            if instr.unit == "load" and index + 1 < len(m.watched):
                m.watched[index + 1] = 1  # its load-use penalty looked at the next word
        m.decoded[pc] = (instr, word)
        if instr is not None and m.activity is not None:
            closure = m.activity.wrap(m, instr, word, pc, closure)
    m.code[pc] = closure
    return closure
