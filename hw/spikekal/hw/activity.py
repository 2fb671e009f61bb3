"""The RTL's activity counts in pysim: the energy model's events, from the gateware's own ports.

``Observer(soc)`` elaborates the SoC once (so that it can reach the register file's
ports inside execute) and is the design ``spikekal.hw.pysim_engine.run`` simulates;
its testbench samples, in every cycle:

- the core's ports: the fetch port's enable (a RAM fetch), both register-file read
  enables and the write enable, the data port (a RAM load, a RAM store, a store to
  the host device), execute's ``redirect`` (taken branches are the redirects less the
  retired jumps) and the retirement record (instructions by the table's unit);
- the NFU's port (an operation accepted: its kind; ``ready`` low: busy) and every
  port of every bank's memories: a read enable is a row read, a write with any field
  enabled a row written; the neuron rows a tick writes are its updates and those written with
  the spike bit set its spikes, the eligibility fields an elig writes its updates,
  the weights a reward writes its updates. A prop's synaptic operations are the
  currents it writes times the spikes of its mask inside the layer's pre count
  (clipped from the gateware's layer registers by docs/isa.md's rule).

Nothing here adds logic to the design. The ISS's counters
(``spikekal.engines.iss.activity``) give the same ``EVENTS``; tests/hw/test_activity.py
holds them equal.
"""
from __future__ import annotations

from typing import Any

from amaranth.hdl import Fragment

from spikekal.hw.core.execute import Execute
from spikekal.hw.core.layouts import Retirement
from spikekal.isa.table import decode
from spikekal.machine.activity import EVENTS
from spikekal.machine.memory_map import RAM_BASE
from spikekal.nfu.config import SPK, E, I, W
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE

_RAW = {name: (Retirement[name].offset, (1 << Retirement[name].width) - 1)
        for name in ("valid", "trap", "insn")}


class Observer:
    """The design to simulate (``design``) and the testbench that counts its ``events``."""

    def __init__(self, soc):
        self.soc = soc
        self.design = Fragment.get(soc, None)
        self.execute = _find(self.design, Execute)
        self.events = dict.fromkeys(EVENTS, 0)
        self._redirects = 0
        self._decoded: dict[int, str] = {}
        self._op: str | None = None
        self._spikes = 0          # spikes of the running prop inside its layer
        nfu = soc.nfu
        # every read port of every bank's memories, and every write port (with its data)
        self._reads: list[tuple[str, Any]] = []
        self._writes: list[tuple[str, Any]] = []
        if nfu is not None:
            for kind, memories in (("neuron", nfu.neuron_mem), ("pre", nfu.pre_mem),
                                   ("synapse", nfu.syn_mem)):
                for memory in memories:
                    self._reads += [(f"{kind}_read", port) for port in memory.read_ports]
                    self._writes += [(kind, port) for port in memory.write_ports]
            row, syn = nfu.neuron_row, nfu.syn_row
            self._current = ((1 << row.shapes[I].width) - 1) << row.offsets[I]
            self._spk_bit = 1 << row.offsets[SPK]
            self._w = ((1 << syn.shapes[W].width) - 1) << syn.offsets[W]
            self._e = ((1 << syn.shapes[E].width) - 1) << syn.offsets[E]

    def _signals(self) -> list:
        core, ex = self.soc.core, self.execute
        signals = [core.ibus.en, ex.rf_read[0].en, ex.rf_read[1].en, ex.rf_write.en,
                   core.dbus.en, core.dbus.write, core.dbus.addr, ex.redirect,
                   core.retire.as_value()]
        nfu = self.soc.nfu
        if nfu is not None:
            signals += [nfu.port.valid, nfu.port.ready, nfu.port.insn, nfu.port.rs1,
                        nfu.port.rs2]
            signals += [port.en for _, port in self._reads]
            for _, port in self._writes:
                signals += [port.en, port.data]
        return signals

    async def testbench(self, ctx):
        """Count every cycle's events until the simulation ends (run it in the background)."""
        signals = self._signals()
        has_nfu = self.soc.nfu is not None
        while True:
            # the clock's and the reset's values, then the signals during the cycle it ends
            values = await ctx.tick().sample(*signals)
            self._core(values[2:11])
            if has_nfu:
                self._nfu(ctx, values[11:])

    def _core(self, values) -> None:
        fetch, read0, read1, write, d_en, d_write, d_addr, redirect, raw = values
        events = self.events
        events["cycles"] += 1
        events["fetch"] += fetch
        events["rf_read"] += read0 + read1
        events["rf_write"] += write
        if d_en:
            if not d_write:
                events["ram_load"] += 1
            elif RAM_BASE <= d_addr:
                events["ram_store"] += 1
            else:
                events["host_store"] += 1
        self._redirects += redirect
        if raw & 1 and not raw >> _RAW["trap"][0] & 1:
            events[self._unit(raw >> _RAW["insn"][0] & _RAW["insn"][1])] += 1

    def _unit(self, word: int) -> str:
        unit = self._decoded.get(word)
        if unit is None:
            instr = decode(word)
            assert instr is not None, "a retired word decodes (an illegal one traps)"
            unit = self._decoded[word] = f"insn.{instr.unit}"
        return unit

    def _nfu(self, ctx, values) -> None:
        valid, ready, insn, rs1, rs2 = values[:5]
        events = self.events
        events["nfu_busy"] += not ready
        if valid and ready:
            instr = decode(insn)
            assert instr is not None, "the core offers the NFU only the table's NFU rows"
            self._op = op = instr.extra["op"]
            events[f"nfu.{op}"] += 1
            if op == "prop":
                self._spikes = (rs2 & ((1 << self._pre_count(ctx, rs1)) - 1)).bit_count()
        op = self._op
        reads = len(self._reads)
        for (event, _), enabled in zip(self._reads, values[5:5 + reads], strict=True):
            events[event] += enabled
        for k, (kind, _) in enumerate(self._writes):
            enabled, data = values[5 + reads + 2 * k:7 + reads + 2 * k]
            if not enabled:
                continue
            events[f"{kind}_write"] += 1
            if kind == "neuron" and op == "tick":
                events["neuron_update"] += 1
                events["spike"] += data & enabled & self._spk_bit != 0
            elif kind == "neuron" and op == "prop" and enabled & self._current:
                events["sop"] += self._spikes
            elif kind == "synapse" and op == "elig" and enabled & self._e:
                events["elig_update"] += 1
            elif kind == "synapse" and op == "reward" and enabled & self._w:
                events["weight_update"] += 1

    def _pre_count(self, ctx, layer: int) -> int:
        """The pre count of ``layer`` clipped as docs/isa.md says, from the gateware's
        registers (0 for a layer that does not exist)."""
        nfu = self.soc.nfu
        c = nfu.config
        if layer >= c.layers:
            return 0
        base = LAYER_BASE + LAYER_STRIDE * layer
        pre_base, pre_count = ctx.get(nfu.cfg[base]), ctx.get(nfu.cfg[base + 1])
        w_base = ctx.get(nfu.cfg[base + 4])
        return max(0, min(pre_count, 32, c.neurons - pre_base, c.syn_rows - w_base))

    def counts(self) -> dict[str, int]:
        """The events counted so far (taken branches: the redirects less the jumps)."""
        out = dict(self.events)
        out["branch_taken"] = self._redirects - out["insn.jump"]
        return out


def _find(fragment, kind):
    """The elaboratable of type ``kind`` in an elaborated design."""
    for origin in getattr(fragment, "origins", None) or ():
        if isinstance(origin, kind):
            return origin
    for sub, _, _ in fragment.subfragments:
        found = _find(sub, kind)
        if found is not None:
            return found
    return None



def rtl_events(entry: int, segments, *, ram_size: int, nfu=None,
               max_cycles: int = 1_000_000) -> tuple[dict[str, int], object]:
    """Run a program image on the SoC in pysim with an ``Observer``: (its ``counts()``,
    the ``PysimRun``). ``nfu`` is the NFU's configuration (None: no NFU)."""
    from spikekal.hw.pysim_engine import run
    from spikekal.hw.soc import SoC

    observer = Observer(SoC(entry, segments, ram_size=ram_size, nfu=nfu))
    result = run(observer.soc, max_cycles, observer=observer)
    return observer.counts(), result
