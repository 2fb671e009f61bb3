"""The retirement record as Python values, and what an RTL engine reports from it.

Every RTL engine (pysim, Verilator) samples the core's ``retire`` port (the
``layouts.Retirement`` struct) as one integer; ``Retired.from_raw`` splits it into
fields, ``trace_row`` makes the commit-trace row of a retired instruction and
``outcome`` the ISS's ``Outcome`` of the halting (or first unrun) instruction. The
record carries everything these need, so nothing here decodes an instruction word.
"""
from __future__ import annotations

from dataclasses import make_dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

from spikekal.hw.core.layouts import PIPELINE_FILL, Halt, Retirement
from spikekal.machine.outcome import Cause, Illegal, Outcome, Reason
from spikekal.machine.trace import MEM_LOAD, MEM_NONE, MEM_STORE

# (name, bit offset, mask) of each field of the raw record
FIELDS = [(name, Retirement[name].offset, (1 << Retirement[name].width) - 1)
          for name in Retirement.members]
HALT_OFFSET = Retirement["halt"].offset
HALT_MASK = (1 << Retirement["halt"].width) - 1
TRAP_BIT = Retirement["trap"].offset


def _from_raw(cls, raw: int, cycle: int):
    """The record in the retirement port's bits ``raw``, sampled in ``cycle``."""
    values = {name: raw >> offset & mask for name, offset, mask in FIELDS}
    del values["valid"]
    values["halt"] = Halt(values["halt"])
    return cls(**values, cycle=cycle)


if TYPE_CHECKING:
    # fields made from layouts.Retirement at import, which a type checker cannot see
    Retired: TypeAlias = Any
else:
    Retired = make_dataclass(
        "Retired",
        [(name, Halt if name == "halt" else int) for name in Retirement.members if name != "valid"]
        + [("cycle", int)],
        frozen=True,
        namespace={"from_raw": classmethod(_from_raw), "__module__": __name__, "__doc__": (
            "One retirement-port record: the fields of ``layouts.Retirement`` (``halt`` a "
            "``Halt``) and ``cycle``, the cycle in which it retired (memory/writeback).")})


def start_cycle(record: Retired) -> int:
    """Cycles before the instruction (what its cycle CSR read returns), the ISS's ``cycle``.

    It retired in cycle c, so it left execute in c - 1, where the counter reads
    c - 1 - PIPELINE_FILL, after waiting ``unit_wait`` cycles on its unit.
    """
    return record.cycle - 1 - PIPELINE_FILL - record.unit_wait


def trace_row(record: Retired) -> tuple:
    """The commit-trace row (``spikekal.machine.trace.ROW_FIELDS``) of a retired,
    non-trapping record.

    An NFU instruction's latency is its wait: accepted in its first execute cycle, its
    result comes ``latency`` cycles later (docs/hardware.md).
    """
    if record.mem_wmask:
        mem, mask, data = MEM_STORE, record.mem_wmask, record.mem_wdata
    elif record.mem_rmask:
        mem, mask, data = MEM_LOAD, record.mem_rmask, 0
    else:
        mem, mask, data = MEM_NONE, 0, 0
    return (record.pc, record.insn, record.rd_addr, record.rd_wdata, mem,
            record.mem_addr if mem else 0, bin(mask).count("1"), data, record.nfu,
            record.unit_wait if record.nfu else 0, start_cycle(record))


_ADDRESS_CAUSES = (Cause.MISALIGNED_FETCH, Cause.MISALIGNED_LOAD, Cause.MISALIGNED_STORE,
                   Cause.BUS_ERROR_FETCH, Cause.BUS_ERROR_LOAD, Cause.BUS_ERROR_STORE)


def outcome(record: Retired, instret: int, *, halted: bool,
            max_cycles: int | None = None) -> Outcome:
    """The run's ``Outcome``, as the ISS reports it (docs/iss.md).

    ``record`` is the halting record when ``halted``, else the first one the run did
    not execute (a limit: ``max_cycles`` when that was reached, else the instruction
    count). ``cycles``: cycles before the next instruction, i.e. before the halting
    one unless it retired.
    """
    cycles = start_cycle(record)
    if not halted:
        detail = (f"limit of {max_cycles} cycles" if max_cycles is not None
                  and cycles >= max_cycles else f"limit of {instret} instructions")
        return Outcome(Reason.LIMIT, record.pc, instret, cycles, word=record.insn,
                       detail=detail)
    cause, value = Cause(record.halt.value), record.halt_value
    reason = cause.reason
    assert reason is not None, "a halting record names its cause"
    word = None if cause == Cause.BUS_ERROR_FETCH else record.insn
    if reason == Reason.EXIT:
        return Outcome(reason, record.pc, instret, cycles + (not record.trap),
                       code=value, word=word)
    addr = value if cause in _ADDRESS_CAUSES else None
    return Outcome(reason, record.pc, instret, cycles, word=word, addr=addr,
                   detail=cause.describe(value, 1 << record.mem_size, Illegal(record.illegal),
                                         csr=record.insn >> 20))
