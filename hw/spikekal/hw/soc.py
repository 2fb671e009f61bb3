"""The SoC: core + NFU + RAM + host device, with the memory map of docs/iss.md ("Machine").

RAM (``RAM_BASE``, ``ram_size`` bytes, code and data, initialised from an image of
``(addr, bytes)`` segments) has a fetch read port, a data read port and a byte-lane
write port. The host device at ``HOST_BASE`` takes stores only: any width at +0x0
prints the low byte on the console, a word at +0x4 ends the run (the core halts on
the ``exit`` answer), a word at +0x8 appends to the trace stream; every other access
outside RAM is a bus error. These rules are the ISS's (``spikekal.engines.iss.machine``).
"""
from amaranth import Module
from amaranth.lib import wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from spikekal.errors import UserError
from spikekal.hw.core.core import Core
from spikekal.hw.core.layouts import Retirement
from spikekal.hw.core.pma import DeviceRegister, MemoryMap
from spikekal.hw.nfu.unit import NFU
from spikekal.machine.memory_map import (DEFAULT_RAM_SIZE, HOST_BASE, HOST_CONSOLE,  # noqa: F401
                                 HOST_EXIT, HOST_TRACE, RAM_BASE)
from spikekal.nfu.config import NFUConfig

BYTE, HALF, WORD = 0, 1, 2  # access sizes, log2 of the byte count


def memory_map(ram_size: int) -> MemoryMap:
    """The machine's memory map: RAM and the three host device registers."""
    return MemoryMap(RAM_BASE, ram_size, (
        DeviceRegister(HOST_CONSOLE, (BYTE, HALF, WORD)),
        DeviceRegister(HOST_EXIT, (WORD,), exit=True),
        DeviceRegister(HOST_TRACE, (WORD,)),
    ))


def ram_words(segments, ram_size: int) -> list[int]:
    """The RAM's initial 32-bit words from ``(addr, bytes)`` segments (must fit the RAM),
    up to the last one a segment reaches: the rest are zero, and a memory's init may
    stop short of its depth (so a large RAM costs no word-by-word initial value)."""
    image = ram_image(segments, ram_size, whole=False)
    words = [int.from_bytes(image[i:i + 4], "little") for i in range(0, len(image), 4)]
    while words and words[-1] == 0:
        words.pop()
    return words


def ram_image(segments, ram_size: int, whole: bool = True) -> bytearray:
    """The RAM's initial bytes from ``(addr, bytes)`` segments (must fit the RAM): all of
    it, or without ``whole`` up to the last word a segment reaches."""
    if ram_size <= 0 or ram_size % 4:
        raise UserError(f"RAM size {ram_size}: must be a positive multiple of 4 bytes")
    segments = list(segments)
    for addr, data in segments:
        offset = addr - RAM_BASE
        if offset < 0 or offset + len(data) > ram_size:
            raise UserError(f"segment at {addr:#010x} ({len(data)} bytes) does not fit the "
                            f"RAM [{RAM_BASE:#010x}, {RAM_BASE + ram_size:#010x})")
    used = max((addr - RAM_BASE + len(data) for addr, data in segments), default=0)
    image = bytearray(ram_size if whole else -(-used // 4) * 4)
    for addr, data in segments:
        image[addr - RAM_BASE:addr - RAM_BASE + len(data)] = data
    return image


def check_entry(entry: int, ram_size: int) -> None:
    """Refuse an entry point outside the RAM (the core could not fetch it)."""
    if not RAM_BASE <= entry < RAM_BASE + ram_size:
        raise UserError(f"entry point {entry:#010x} lies outside the RAM "
                        f"[{RAM_BASE:#010x}, {RAM_BASE + ram_size:#010x})")


class SoC(wiring.Component):
    """Core, RAM, host device and (given an ``NFUConfig``) the NFU on the core's NFU port.

    The engine watches ``retire``, ``console_*``, ``trace_*``. Without an NFU the
    table's NFU instructions are illegal, as on the ISS without one.

    ``console_valid``/``trace_valid`` pulse in the cycle the store retires.
    ``cycles`` counts clock cycles from reset (the engine's clock when it does not
    sample every cycle; the core's own counter can be written by the program).
    ``reset_pc`` is the first instruction's address, ``entry`` unless driven: a
    compiled model (Verilator) drives it, so one build serves every program.

    ``engine`` false leaves out the ports only a simulation engine uses (``retire``,
    ``cycles``, ``reset_pc``: the first instruction is ``entry``), as an FPGA build
    would: Yosys then removes the retirement logic, and ``spikekal synth soc`` measures
    the machine, not its observation.
    """

    def __init__(self, entry: int = RAM_BASE, segments=(), *, ram_size: int = DEFAULT_RAM_SIZE,
                 nfu: NFUConfig | None = None, engine: bool = True):
        check_entry(entry, ram_size)
        self.entry = entry
        self.ram_size = ram_size
        self.engine = engine
        self.init = ram_words(segments, ram_size)
        engine_ports = {"reset_pc": In(32, init=entry), "retire": Out(Retirement),
                        "cycles": Out(64)} if engine else {}
        super().__init__({
            **engine_ports,
            "console_valid": Out(1),
            "console_data": Out(8),
            "trace_valid": Out(1),
            "trace_data": Out(32),
        })
        self.core = Core(memory_map(ram_size), reset_pc=self.reset_pc if engine else entry,
                         nfu=nfu is not None)
        self.nfu = NFU(nfu) if nfu is not None else None

    def elaborate(self, platform):
        m = Module()
        m.submodules.core = core = self.core
        if self.nfu is not None:
            m.submodules.nfu = self.nfu
            wiring.connect(m, core.nfu, self.nfu.port)
        m.submodules.ram = ram = Memory(shape=32, depth=self.ram_size // 4, init=self.init)
        fetch = ram.read_port()
        load = ram.read_port()
        store = ram.write_port(granularity=8)
        ibus, dbus = core.ibus, core.dbus
        # One module per group of signals that settle together (pysim runs each once).
        m.submodules.responses = resp = Module()
        m.submodules.requests = req = Module()
        resp.d.comb += [ibus.data.eq(fetch.data), dbus.rdata.eq(load.data)]
        word_index = (dbus.addr - RAM_BASE)[2:]
        req.d.comb += [
            fetch.addr.eq((ibus.addr - RAM_BASE)[2:]),
            fetch.en.eq(ibus.en),
            load.addr.eq(word_index),
            load.en.eq(dbus.en & ~dbus.write),
            store.addr.eq(word_index),
            store.data.eq(dbus.wdata),
        ]
        # the core only issues accesses its memory map allows, so the address decides
        with req.If(dbus.en & dbus.write & (dbus.addr >= RAM_BASE)):
            req.d.comb += store.en.eq(dbus.wmask)
        host_write = dbus.en & dbus.write
        m.d.sync += [
            self.console_valid.eq(host_write & (dbus.addr == HOST_CONSOLE)),
            self.console_data.eq(dbus.wdata[:8]),
            self.trace_valid.eq(host_write & (dbus.addr == HOST_TRACE)),
            self.trace_data.eq(dbus.wdata),
        ]
        if self.engine:
            m.d.comb += self.retire.eq(core.retire)
            m.d.sync += self.cycles.eq(self.cycles + 1)
        return m
