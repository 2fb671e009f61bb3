"""The RV32IM + Zicsr-counters core: three in-order stages, fetch | execute | memory/writeback.

Fetch: the instruction port is addressed with the next pc, so the word for ``pc_f``
is on the port during the fetch cycle; ``Decoder`` decodes it and its source
registers are read (synchronous, write-transparent register file) into execute,
which keeps them while it stalls (plus the one write it may miss, ``late``).
Execute (``Execute``): forwarding, hazards, datapath, divider, counters, NFU port,
halts, the data access. Memory/writeback (``writeback_stage``): load alignment,
register write, retirement record. This module holds the pipeline registers between
the stages and the wiring (execute's ports joined to the core's with
``wiring.connect``); docs/core.md has the diagram, hazards and the cycle model.
"""
from amaranth import Const, Module, Mux, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import Out, connect, flipped

from spikekal.isa.table import BY_NAME
from spikekal.hw.core.decoder import Decoder
from spikekal.hw.core.execute import Execute
from spikekal.hw.core.layouts import DataBus, ExecuteOut, FetchBus, Retirement
from spikekal.hw.core.pma import MemoryMap
from spikekal.hw.nfu.port import NFUPort
from spikekal.hw.core.writeback import writeback_stage

A0, A7 = 10, 17
ECALL_WORD = BY_NAME["ecall"].match  # ecall reads a7 and a0 through rs1/rs2


def source_registers(insn):
    """(rs1, rs2) register numbers the instruction word reads (a7, a0 for ecall)."""
    ecall = insn == ECALL_WORD
    return Mux(ecall, A7, insn[15:20]), Mux(ecall, A0, insn[20:25])


class Core(wiring.Component):
    """RV32IM core with counters, an NFU port and a retirement port.

    ``memory_map`` says which accesses are legal (a fault halts in execute);
    ``reset_pc`` is the first instruction: a constant, or a value the SoC drives (so one
    compiled model serves every entry point); with ``nfu=False`` the table's NFU rows
    decode as illegal instructions and the NFU port stays idle.
    """

    ibus: Out(FetchBus())
    dbus: Out(DataBus())
    nfu: Out(NFUPort())
    retire: Out(Retirement)
    halted: Out(1)

    def __init__(self, memory_map: MemoryMap, *, reset_pc: int | Value, nfu: bool = False):
        if isinstance(reset_pc, int) and reset_pc & 3:
            raise ValueError(f"reset pc {reset_pc:#x} is not 4-byte aligned")
        self.memory_map = memory_map
        self.reset_pc = Const(reset_pc, 32) if isinstance(reset_pc, int) else reset_pc
        self.has_nfu = nfu
        super().__init__()

    def elaborate(self, platform):
        m = Module()
        m.submodules.decoder = decoder = Decoder(nfu=self.has_nfu)
        m.submodules.execute = ex = Execute(self.memory_map)
        xm = Signal(ExecuteOut)
        m.submodules.writeback = writeback_stage(xm, self.dbus.rdata, ex.rf_write, self.retire)
        rd1, rd2 = ex.rf_read

        # Glue is split into modules by when its inputs settle (fetch glue reads registers,
        # request glue reads execute's outputs) so pysim evaluates each about once.
        m.submodules.fetch_glue = fg = Module()
        m.submodules.request_glue = rg = Module()

        # ---- fetch: the word for pc_f is on the port; decode it, read its registers --
        pc_f = Signal(32)
        f_valid = Signal()                      # false only before the first word arrives
        f_err = Signal(init=1)                  # pc_f is outside the RAM (decided with pc_f)
        f_insn = Mux(f_err, 0, self.ibus.data)  # word 0 is illegal
        f_rs1, f_rs2 = source_registers(f_insn)
        next_pc = Mux(f_valid, ex.next_pc, self.reset_pc)  # f_valid: after cycle 0
        next_err = Mux(f_valid, ex.next_fault, ~self.memory_map.in_ram(self.reset_pc))
        fx = ex.fx
        fg.d.comb += [decoder.insn.eq(f_insn), rd1.addr.eq(f_rs1), rd2.addr.eq(f_rs2)]
        # forwarding and the load-use stall, decided now against the instruction leaving
        # execute (it is in M/W when this word is in execute; a stall means it left none)
        ahead = ex.fire & ex.writes
        ahead_rd = ex.out.rd
        dec_f = decoder.dec
        hit_rs1, hit_rs2 = ahead_rd == f_rs1, ahead_rd == f_rs2
        reads_rs1 = (dec_f.rs1_used | dec_f.is_ecall) & hit_rs1
        reads_rs2 = (dec_f.rs2_used | dec_f.is_ecall) & hit_rs2
        m.d.sync += [
            fx.fwd_rs1.eq(ahead & ~ex.loads & hit_rs1),
            fx.fwd_rs2.eq(ahead & ~ex.loads & hit_rs2),
            fx.load_use.eq(ahead & ex.loads & (reads_rs1 | reads_rs2)),
        ]
        rg.d.comb += [
            self.ibus.addr.eq(next_pc),
            self.ibus.en.eq(~ex.stall),
            # a stalled execute keeps the operands it read (``late`` has what it missed)
            rd1.en.eq(~ex.stall),
            rd2.en.eq(~ex.stall),
        ]
        with m.If(~ex.stall):
            m.d.sync += [
                pc_f.eq(next_pc),
                f_err.eq(next_err),
                fx.fetch_pc.eq(next_pc),
                f_valid.eq(1),
                fx.valid.eq(f_valid & ~ex.redirect & ~ex.halting & ~self.halted),
                fx.pc.eq(pc_f),
                fx.insn.eq(f_insn),
                fx.dec.eq(decoder.dec),
                fx.imm.eq(decoder.imm),
                fx.ferr.eq(f_err),
                fx.rs1.eq(f_rs1),
                fx.rs2.eq(f_rs2),
            ]
        with m.If(ex.halting):
            m.d.sync += self.halted.eq(1)

        # ---- execute's ports are the core's (each in its own module: both directions
        # settle at different times, and pysim re-runs a module when any input changes)
        m.submodules.data_port = data_port = Module()
        m.submodules.nfu_port = nfu_port = Module()
        connect(data_port, flipped(self.dbus), ex.dbus)
        connect(nfu_port, flipped(self.nfu), ex.nfu)

        # ---- execute -> memory/writeback ------------------------------------------------
        with m.If(ex.fire):
            m.d.sync += [xm.eq(ex.out), ex.fwd_value.eq(ex.out.result)]
        with m.Else():
            m.d.sync += [xm.valid.eq(0), xm.rd_write.eq(0), xm.is_load.eq(0)]
        # While execute stalls it keeps the operands it read on entry; the one register
        # write it can miss (by the instruction ahead, in its first cycle) is kept here.
        # fx is held while execute stalls, so the write is matched to its sources here.
        late, wr = ex.late, ex.rf_write
        with m.If(~ex.stall):
            m.d.sync += [late.rs1.eq(0), late.rs2.eq(0)]
        with m.Elif(wr.en):
            m.d.sync += [late.rs1.eq(wr.addr == fx.rs1), late.rs2.eq(wr.addr == fx.rs2),
                         late.value.eq(wr.data)]

        return m
