"""The execute stage: operands with forwarding, hazards, datapath, CSRs, halts, data access.

Its inputs are pipeline registers (``fx`` from fetch, ``fwd_value``/``late`` from
memory/writeback) and the register file's read data. The logic is three modules of
expressions (``alu``, ``trap`` build the trees), each reading only the previous one's
struct signal, because Amaranth's simulator re-runs a module whenever a signal it
reads changes: one level per module, one run per cycle. It owns the register file
(read in fetch, written by writeback), the divider, the multiplier, the cycle and
instret counters, the NFU issue state and the unit-wait count, and it drives the data
and NFU ports.
"""
from dataclasses import dataclass

from amaranth import Module, Mux, Signal
from amaranth.lib import data, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from spikekal.hw.core.alu import alu, branch_taken, select, shifter
from spikekal.hw.core.divider import Divider
from spikekal.hw.core.layouts import (PIPELINE_FILL, ASel, DataBus, ExecuteOut, FetchOut,
                                      Forward, Halt, Unit)
from spikekal.hw.core.multiplier import Multiplier
from spikekal.hw.core.pma import MemoryMap
from spikekal.hw.nfu.port import NFUPort
from spikekal.hw.core.trap import decide_halt, misaligned_target, why_illegal
from spikekal.hw.flat import flat

# Level 1 -> level 2 of the execute stage (see ``Execute.elaborate``).
Operands = data.StructLayout({
    "x": FetchOut,
    "rs1": 32,
    "rs2": 32,
    "side": 32,        # rd value from the CSR (its old value), divider or NFU
    "shifted": 32,     # the ALU's right shifter on this level's operands (see alu.shifter)
    "load_use": 1,
    "stall": 1,
    "fire": 1,
    "nfu_write": 1,
    "nfu_issued": 1,
})

# Level 2 -> level 3.
Datapath = data.StructLayout({
    "o": Operands,
    "addr": 32,
    "target": 32,
    "target_in_ram": 1,
    "redirect": 1,     # jump or taken branch (the target may still trap)
    "csr_writes": 1,
    "csr_new": 32,
    "result": 32,      # rd value of every class but loads
    "trap": 1,         # any halt but the exit store
    "exit": 1,         # a store to the exit register
    "halt": Halt,
    "halt_value": 32,
})


def alu_inputs(x, rs1, rs2):
    """The ALU's operands ``(a, b)`` for the instruction ``x`` (a ``FetchOut``) reading
    ``rs1`` and ``rs2``: a is rs1, the pc or 0, b is rs2 or the immediate. Level 1 (the
    shifter) and level 2 (the ALU) each make their own: made once and carried in
    ``Operands``, they cost the core 195 LUT4s and 1.6 MHz on ECP5 (docs/core.md)."""
    dec = x.dec
    return (Mux(dec.a_sel == ASel.RS1, rs1, Mux(dec.a_sel == ASel.PC, x.pc, 0)),
            Mux(dec.b_imm, x.imm, rs2))


class Execute(wiring.Component):
    """Execute stage: decides this cycle's stall, result, redirect, halt and data access.

    ``out`` is the payload memory/writeback receives when ``fire``. ``dbus`` issues
    the data access (its ``rdata`` is read by memory/writeback, a cycle later), ``nfu``
    the NFU request (zero unless an NFU instruction is in execute). The register
    file's ports are attributes: ``rf_read`` (two, synchronous, transparent to
    ``rf_write``) for fetch, ``rf_write`` for writeback. ``cycle`` and ``instret`` are
    the counter registers (a CSR write replaces one half of either); ``counting``
    holds what the instruction that left execute last does to them, applied a cycle
    later (so no counter's enable waits for the halt decision) and forwarded to the
    reads in between (``counters``). ``next_pc`` and ``next_fault`` (whether that word is
    outside the RAM) are what fetch takes when execute advances.
    """

    fx: In(FetchOut)
    fwd_value: In(32)
    late: In(Forward)

    dbus: Out(DataBus())
    nfu: Out(NFUPort())
    out: Out(ExecuteOut)
    stall: Out(1)
    fire: Out(1)
    writes: Out(1)
    loads: Out(1)
    next_pc: Out(32)
    next_fault: Out(1)
    redirect: Out(1)
    halting: Out(1)

    def __init__(self, memory_map: MemoryMap):
        self._map = memory_map
        self.regs = Memory(shape=32, depth=32, init=[])
        self.rf_write = self.regs.write_port()
        self.rf_read = [self.regs.read_port(transparent_for=(self.rf_write,)) for _ in range(2)]
        self.cycle = Signal(64, init=-PIPELINE_FILL & (1 << 64) - 1)
        self.instret = Signal(64)
        # retired: it retired; write: it wrote a counter (cycle, else instret) with value
        self.counting = Signal(data.StructLayout({"retired": 1, "write": 1, "cycle": 1,
                                                  "value": 64}), name="counting")
        super().__init__()

    def counters(self):
        """(cycle, instret) as the instruction in execute reads them: a counter write of
        the instruction ahead is forwarded, and instret counts that instruction."""
        c = flat(self.counting)
        written = c.write & c.cycle
        return (Mux(written, c.value, self.cycle),
                Mux(c.write & ~c.cycle, c.value, self.instret + c.retired))

    def elaborate(self, platform):
        m = Module()
        m.submodules.regs = self.regs
        m.submodules.divider = divider = Divider()
        m.submodules.multiplier = multiplier = Multiplier()
        # Three combinational levels, each its own module reading only the previous
        # level's one struct signal, so that pysim runs each once per cycle:
        # operands (from registers), datapath (from operands), commit (from datapath).
        m.submodules.operands = ops = Module()
        m.submodules.datapath = dp = Module()
        m.submodules.commit = cm = Module()
        units = _Units(divider, multiplier, Signal(name="nfu_issued"),
                       Signal(16, name="unit_wait"))
        o = self._operands(ops, units)
        d = self._datapath(dp, o, units)
        self._commit(cm, d, units)
        self._state(m, d, units)
        return m

    def _operands(self, ops, units) -> Signal:
        """Level 1: operands with forwarding, hazards, counter and unit reads."""
        o = Signal(Operands)
        nfu, divider, multiplier = self.nfu, units.divider, units.multiplier
        # fields are read through ``flat`` (one slice each, see spikekal.hw.flat)
        fx, late = flat(self.fx), flat(self.late)
        dec = fx.dec
        unit = dec.unit

        def operand(forwarded, missed, read):
            """A source register's value: forwarded, else missed while stalled, else as
            read."""
            return Mux(forwarded, self.fwd_value, Mux(missed, late.value, read))
        hazard = fx.load_use
        unit_wait = (((unit == Unit.DIV) & ~divider.done)
                     | ((unit == Unit.MUL) & ~multiplier.done)
                     | ((unit == Unit.NFU) & ~(units.nfu_issued & nfu.result_valid)))
        stalls = fx.valid & (hazard | unit_wait)
        cycle, instret = self.counters()
        counter = Mux(dec.csr_cycle, cycle, instret)
        old = Mux(dec.csr_high, counter[32:], counter[:32])
        rs1 = operand(fx.fwd_rs1, late.rs1, self.rf_read[0].data)
        rs2 = operand(fx.fwd_rs2, late.rs2, self.rf_read[1].data)
        a, b = alu_inputs(fx, rs1, rs2)
        ops.d.comb += [
            o.x.eq(self.fx),
            o.rs1.eq(rs1),
            o.rs2.eq(rs2),
            o.shifted.eq(shifter(dec.alu_op, a, b[:5])),
            o.load_use.eq(hazard),
            o.stall.eq(stalls),
            o.fire.eq(fx.valid & ~stalls),
            o.side.eq(select(unit, {Unit.CSR: old, Unit.DIV: divider.result,
                                    Unit.MUL: multiplier.result, Unit.NFU: nfu.result})),
            o.nfu_write.eq(nfu.result_write),
            o.nfu_issued.eq(units.nfu_issued),
        ]
        return o

    def _datapath(self, dp, o, units) -> Signal:
        """Level 2: ALU, branch, addresses, CSR value, halts; the divider's and multiplier's
        operands."""
        d = Signal(Datapath)
        divider, multiplier = units.divider, units.multiplier
        of = flat(o)
        x, rs1, rs2 = of.x, of.rs1, of.rs2
        dec, insn = x.dec, x.insn
        unit = dec.unit
        funct3 = insn[12:15]
        a, b = alu_inputs(x, rs1, rs2)
        csr_src = Mux(funct3[2], insn[15:20], rs1)
        addr = (rs1 + x.imm)[:32]
        target = (Mux(dec.is_jalr, rs1, x.pc) + x.imm)[:32] & ~1
        redirect = (unit == Unit.JUMP) | ((unit == Unit.BRANCH) & branch_taken(funct3, rs1, rs2))
        csr_writes = (funct3[:2] == 1) | (insn[15:20] != 0)
        decide_halt(dp, self._map, x, rs1, rs2, addr, target, redirect, x.dec.csr_known,
                    csr_writes, d.halt, d.halt_value, d.trap)
        starts = x.valid & ~of.load_use
        dp.d.comb += [
            d.o.eq(o),
            d.addr.eq(addr),
            d.target.eq(target),
            d.target_in_ram.eq(self._map.in_ram(target)),
            d.redirect.eq(redirect),
            d.csr_writes.eq(csr_writes),
            d.exit.eq(self._map.is_exit(addr, unit == Unit.STORE, funct3[:2])),
            # for a CSR instruction ``side`` is the counter's old value
            d.csr_new.eq(select(funct3[:2], {1: csr_src, 2: of.side | csr_src,
                                             3: of.side & ~csr_src})),
            d.result.eq(select(unit, {
                Unit.ALU: alu(dec.alu_op, a, b, of.shifted),
                Unit.JUMP: (x.pc + 4)[:32],
            }, of.side)),
            divider.dividend.eq(rs1),
            divider.divisor.eq(rs2),
            divider.is_signed.eq(~funct3[0]),
            divider.want_rem.eq(funct3[1]),
            divider.start.eq(starts & (unit == Unit.DIV) & ~divider.busy & ~divider.done),
            divider.ack.eq(of.fire),
            multiplier.a.eq(rs1),
            multiplier.b.eq(rs2),
            multiplier.funct3.eq(funct3),
            multiplier.start.eq(starts & (unit == Unit.MUL) & ~multiplier.done),
            multiplier.ack.eq(of.fire),
        ]
        return d

    def _commit(self, cm, d, units) -> None:
        """Level 3: commit decisions, the payload for memory/writeback, the data and NFU
        ports."""
        nfu = self.nfu
        d = flat(d)
        o = d.o
        x, rs1, rs2, fire = o.x, o.rs1, o.rs2, o.fire
        dec, insn = x.dec, x.insn
        unit = dec.unit
        funct3 = insn[12:15]
        addr, trap = d.addr, d.trap
        rd = insn[7:12]
        writes_rd = Mux(unit == Unit.NFU, o.nfu_write, dec.rd_write) & (rd != 0)
        is_load = unit == Unit.LOAD
        is_store = unit == Unit.STORE
        size = funct3[:2]
        bytes_mask = Mux(size == 0, 0b0001, Mux(size == 1, 0b0011, 0b1111))
        store_value = Mux(size == 0, rs2[:8], Mux(size == 1, rs2[:16], rs2))
        mem_ok = (is_load | is_store) & ~trap
        # fetch steers on the jump's own trap condition (``misaligned_target``), not on the
        # whole halt decision (the load/store checks); it takes next_pc only when execute
        # advances, so ``steer`` needs no stall
        steer = x.valid & d.redirect & ~misaligned_target(d.target)
        taken = steer & fire
        sequential = (x.fetch_pc + 4)[:32]
        is_nfu = x.valid & (unit == Unit.NFU)
        nfu_insn = Mux(is_nfu, insn, 0)
        out, dbus = self.out, self.dbus
        cm.d.comb += [
            # the NFU sees an instruction only while one is in execute (saves toggling)
            nfu.insn.eq(nfu_insn),
            nfu.rs1.eq(Mux(is_nfu, rs1, 0)),
            nfu.rs2.eq(Mux(is_nfu, rs2, 0)),
            nfu.tag.eq(nfu_insn[7:12]),
            nfu.valid.eq(is_nfu & ~o.load_use & ~o.nfu_issued),
            self.stall.eq(o.stall),
            self.fire.eq(fire),
            self.redirect.eq(taken),
            self.next_pc.eq(Mux(steer, d.target, sequential)),
            # whether the word at next_pc faults, from each candidate's own check (a
            # check after the choice would lengthen fetch's path to the register file)
            self.next_fault.eq(~Mux(steer, d.target_in_ram, self._map.in_ram(sequential))),
            self.halting.eq(fire & (trap | d.exit)),
            dbus.en.eq(fire & mem_ok),
            dbus.write.eq(is_store),
            dbus.addr.eq(addr),
            dbus.wmask.eq((bytes_mask << addr[:2])[:4]),
            dbus.wdata.eq(Mux(size == 0, rs2[:8].replicate(4),
                              Mux(size == 1, rs2[:16].replicate(2), rs2))),
            out.valid.eq(1),
            out.pc.eq(x.pc),
            out.insn.eq(insn),
            out.rd.eq(rd),
            # trap aside, for the forwarding decision (nothing behind a trap executes)
            self.writes.eq(writes_rd),
            self.loads.eq(is_load),
            out.rd_write.eq(writes_rd & ~trap),
            out.result.eq(d.result),
            out.is_load.eq(is_load & ~trap),
            out.funct3.eq(funct3),
            out.mem_addr.eq(Mux(mem_ok, addr, 0)),
            out.mem_rmask.eq(Mux(mem_ok & is_load, bytes_mask, 0)),
            out.mem_wmask.eq(Mux(mem_ok & is_store, bytes_mask, 0)),
            out.mem_wdata.eq(Mux(mem_ok & is_store, store_value, 0)),
            out.mem_size.eq(Mux(is_load | is_store, size, 0)),
            out.nfu.eq(dec.nfu),
            out.illegal.eq(why_illegal(dec, dec.csr_known)),
            out.halt.eq(d.halt),
            out.halt_value.eq(d.halt_value),
            out.unit_wait.eq(units.unit_wait),
        ]

    def _state(self, m, d, units) -> None:
        """The registers execute owns: NFU issue, unit wait, the counters."""
        nfu, fire = self.nfu, self.fire
        d = flat(d)
        o = d.o
        dec = o.x.dec
        nfu_issued, unit_wait = units.nfu_issued, units.unit_wait
        retiring = fire & ~d.trap
        csr_write = fire & (dec.unit == Unit.CSR) & d.csr_writes & ~d.trap
        unit_waiting = o.stall & ~o.load_use      # on its own unit (divider, multiplier, NFU)
        with m.If(nfu.valid & nfu.ready):
            m.d.sync += nfu_issued.eq(1)
        with m.Elif(fire):
            m.d.sync += nfu_issued.eq(0)
        with m.If(fire):
            m.d.sync += unit_wait.eq(0)
        with m.Elif(unit_waiting & (unit_wait != 0xFFFF)):
            m.d.sync += unit_wait.eq(unit_wait + 1)
        # the counters take the instruction's effect in the next cycle (``counters``)
        cycle, instret = self.counters()
        new, high = d.csr_new, dec.csr_high
        old = Mux(dec.csr_cycle, cycle, instret)
        counting = self.counting
        m.d.sync += [counting.retired.eq(retiring), counting.write.eq(csr_write),
                     counting.cycle.eq(dec.csr_cycle),
                     counting.value.eq(Mux(high, new.as_unsigned() << 32 | old[:32],
                                           old[32:] << 32 | new)),
                     self.cycle.eq(cycle + 1), self.instret.eq(instret)]


@dataclass
class _Units:
    """The execute stage's multi-cycle units and the state of their waits."""

    divider: Divider
    multiplier: Multiplier
    nfu_issued: Signal       # the NFU accepted the instruction in execute
    unit_wait: Signal        # cycles it has waited on its unit so far (saturating)
