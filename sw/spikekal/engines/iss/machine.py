"""Machine state of the ISS: registers, RAM, the host device, counters and the code cache.

The memory map is ``spikekal.machine.memory_map`` (docs/iss.md, "Machine"): RAM at
``RAM_BASE`` (size a parameter), the host device at ``HOST_BASE``; any other address is a
bus error. RAM is
one bytearray with typed memoryviews over it so that aligned loads and stores are a
single index operation in the translated instructions.
"""
from __future__ import annotations

import mmap

import sys

from spikekal.errors import UserError
from spikekal.isa.table import CSRS
from spikekal.machine.outcome import Cause, Halt
from spikekal.engines.iss.timing import DEFAULT_TIMING, TimingModel
from spikekal.machine.memory_map import (DEFAULT_RAM_SIZE, HOST_BASE, HOST_CONSOLE,  # noqa: F401
                                 HOST_EXIT, HOST_TRACE, RAM_BASE)


MASK32 = 0xFFFF_FFFF
MASK64 = (1 << 64) - 1
SINK = 32  # register slot that takes writes to x0, so x0 itself always reads 0

if sys.byteorder != "little":  # the typed memoryviews below rely on it
    raise ImportError("the ISS needs a little-endian host (RISC-V memory is little-endian)")


class Machine:
    """One hart with its RAM and host device, ready for ``spikekal.engines.iss.run``.

    ``console(byte)`` receives every console write. ``nfu`` is the golden NFU
    (``execute(instr, word, rs1, rs2) -> (value | None, latency)``) or None when the
    program uses no NFU instruction (executing one then is an illegal instruction).
    ``activity``, a ``spikekal.engines.iss.activity.Counters``, counts what the run does (for the
    energy model); without it a run pays nothing for counting.
    """

    def __init__(self, ram_size: int = DEFAULT_RAM_SIZE, *, timing: TimingModel = DEFAULT_TIMING,
                 nfu=None, console=None, activity=None):
        if ram_size <= 0 or ram_size % 4 or RAM_BASE + ram_size > 1 << 32:
            raise UserError(f"RAM size {ram_size}: must be a positive multiple of 4 bytes "
                            f"of at most {(1 << 32) - RAM_BASE} bytes")
        self.ram_size = ram_size
        self.timing = timing
        self.nfu = nfu
        self.activity = activity
        self.console = console if console is not None else (lambda byte: None)
        self.regs = [0] * 33
        self.pc = RAM_BASE
        # anonymous mappings: zero pages the OS gives on first touch, so a large RAM costs
        # only what the program uses (a bytearray would be written whole at creation)
        self.ram = mmap.mmap(-1, ram_size)
        view = memoryview(self.ram)
        self.s8 = view.cast("b")
        self.u16 = view.cast("H")
        self.s16 = view.cast("h")
        self.u32 = view.cast("I")
        self.s32 = view.cast("i")
        # pc -> translated closure; watched[word index] set where a closure depends on
        # that word (its own and, for loads, the next one), so stores there invalidate.
        self.code: dict = {}
        self.decoded: dict = {}  # pc -> (Instr | None, word), for tracing and reports
        self.watched = mmap.mmap(-1, ram_size // 4)
        self.stall = [0]  # extra cycles beyond one per retired instruction
        self.instret = 0
        self.instret_offset = 0  # minstret = instret + offset (set by CSR writes)
        self.cycle_offset = 0
        self.host_trace: list[int] = []
        self.last_nfu = (None, 0)  # (rd value or None, latency) of the latest NFU op

    # -- loading ---------------------------------------------------------------------
    def load(self, entry: int, segments) -> None:
        """Copy ``(addr, bytes)`` segments into RAM and set the pc to ``entry``."""
        for addr, data in segments:
            offset = addr - RAM_BASE
            if offset < 0 or offset + len(data) > self.ram_size:
                raise UserError(f"segment at {addr:#010x} ({len(data)} bytes) does not fit "
                                f"the RAM [{RAM_BASE:#010x}, {RAM_BASE + self.ram_size:#010x})")
            self.ram[offset:offset + len(data)] = data
            self.invalidate_range(offset, len(data))
        self.pc = entry

    def fetch(self, pc: int) -> int | None:
        """The instruction word at ``pc``, or None outside RAM (no side effects)."""
        offset = (pc - RAM_BASE) & MASK32
        if offset < self.ram_size and not offset & 3:
            return self.u32[offset >> 2]
        return None

    # -- the code cache ----------------------------------------------------------------
    def invalidate(self, offset: int) -> None:
        """Forget translations that depend on the RAM word at ``offset`` (a store hit it)."""
        index = offset >> 2
        self.watched[index] = 0
        pc = RAM_BASE + (index << 2)
        for stale in (pc, pc - 4):  # the word itself, and a load looking ahead at it
            self.code.pop(stale, None)
            self.decoded.pop(stale, None)

    def invalidate_range(self, offset: int, length: int) -> None:
        """Forget translations depending on any word in ``[offset, offset + length)``."""
        for word_offset in range(offset & ~3, offset + length, 4):
            if self.watched[word_offset >> 2]:
                self.invalidate(word_offset)

    # -- accesses the fast path leaves to us ---------------------------------------------
    def load_slow(self, addr: int, size: int) -> int:
        """A load the translated code could not do in RAM: misaligned or outside RAM."""
        if addr & (size - 1):
            raise Halt(Cause.MISALIGNED_LOAD, addr=addr, size=size)
        raise Halt(Cause.BUS_ERROR_LOAD, addr=addr, size=size)

    def store_slow(self, addr: int, size: int, value: int) -> None:
        """A store outside RAM (the host device) or misaligned.

        Console: a store of any width at +0x0 prints its low byte. Exit: a word store
        at +0x4 ends the run with that code. Trace: a word store at +0x8 appends the
        word to ``host_trace``. Anything else is a bus error.
        """
        if addr & (size - 1):
            raise Halt(Cause.MISALIGNED_STORE, addr=addr, size=size)
        if addr == HOST_CONSOLE:
            self.console(value & 0xFF)
            return
        if size == 4 and addr == HOST_EXIT:
            raise Halt(Cause.EXIT, code=value & MASK32, addr=addr, retired=True)
        if size == 4 and addr == HOST_TRACE:
            self.host_trace.append(value & MASK32)
            return
        raise Halt(Cause.BUS_ERROR_STORE, addr=addr, size=size)

    # -- counters (Zicsr/Zicntr) -----------------------------------------------------------
    def cycles_before(self, instret: int) -> int:
        """Cycles elapsed before instruction number ``instret`` starts (timing model)."""
        return instret + self.stall[0]

    def read_counter(self, csr: int, instret: int) -> int:
        """The value instruction number ``instret`` reads from counter CSR ``csr``."""
        half = _COUNTER_HALVES[csr]
        value = self._counter64(half[0], instret)
        return value >> 32 if half[1] else value & MASK32

    def write_counter(self, csr: int, value: int, instret: int) -> None:
        """Write ``mcycle``/``minstret`` or a high half from instruction ``instret``.

        The new 64-bit value (the written half joined to the other half as this
        instruction read it) is what the next instruction reads; the counter then
        keeps counting from there.
        """
        name, high = _COUNTER_HALVES[csr]
        now = self._counter64(name, instret)
        new = (value << 32 | now & MASK32) if high else (now & ~MASK32 | value)
        if name == "instret":
            self.instret_offset = new - (instret + 1)
        else:
            self.cycle_offset = new - (self.cycles_before(instret) + 1)

    def _counter64(self, name: str, instret: int) -> int:
        if name == "instret":
            return (instret + self.instret_offset) & MASK64
        return (self.cycles_before(instret) + self.cycle_offset) & MASK64


def _counter_halves() -> dict[int, tuple[str, bool]]:
    """CSR number -> (counter, is the high half), from the table's CSR names."""
    halves = {}
    for name, number in CSRS.items():
        base = name.removeprefix("m")
        high = base.endswith("h")
        halves[number] = (base.removesuffix("h"), high)
    return halves


_COUNTER_HALVES = _counter_halves()
COUNTER_CSRS = frozenset(CSRS.values())
WRITABLE_CSRS = frozenset(number for name, number in CSRS.items() if name.startswith("m"))
