"""Synthesis tops for the core: with and without its retirement port, and with the NFU.

``spikekal synth core`` (``spikekal.hw.synth``) synthesises each: ``core`` and
``core+nfu`` (no retirement port, as an FPGA build) are placed and routed, the three
others counted in cells. The RAM is left out
(it is the SoC's, and 256 KiB would dominate every figure); the buses are ports.
"""
from __future__ import annotations

from typing import Any

from amaranth import Module
from amaranth.lib import wiring
from amaranth.lib.wiring import Out

from spikekal.hw.core.core import Core
from spikekal.hw.core.layouts import DataBus, FetchBus, Retirement
from spikekal.hw.soc import memory_map
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.nfu.config import NFUConfig


class CoreTop(wiring.Component):
    """The core with its buses as ports, ``retire`` only if ``trace``, the NFU if given.

    Without ``retire`` Yosys removes the retirement logic, which a core built for an
    FPGA rather than for trace comparison would not carry.
    """

    def __init__(self, *, trace: bool, nfu: NFUConfig | None = None):
        self._trace, self._nfu = trace, nfu
        members = {"ibus": Out(FetchBus()), "dbus": Out(DataBus()), "halted": Out(1)}
        if trace:
            members["retire"] = Out(Retirement)
        super().__init__(wiring.Signature(members))

    def elaborate(self, platform):
        m = Module()
        m.submodules.core = core = Core(memory_map(DEFAULT_RAM_SIZE), reset_pc=RAM_BASE,
                                        nfu=self._nfu is not None)
        if self._nfu is not None:
            from spikekal.hw.nfu.unit import NFU
            m.submodules.nfu = nfu = NFU(self._nfu)
            wiring.connect(m, core.nfu, nfu.port)
        wiring.connect(m, wiring.flipped(self.ibus), core.ibus)
        wiring.connect(m, wiring.flipped(self.dbus), core.dbus)
        m.d.comb += self.halted.eq(core.halted)
        if self._trace:
            m.d.comb += self.retire.eq(core.retire)
        return m


TOPS: dict[str, dict[str, Any]] = {  # CoreTop keyword arguments
    "core": dict(trace=False),
    "core+retire": dict(trace=True),
    "core+retire+nfu": dict(trace=True, nfu=NFUConfig()),
    "core+nfu": dict(trace=False, nfu=NFUConfig()),
}

