"""The memory/writeback stage: load data alignment, the register write and the retirement record.

Load data arrive from the data port one cycle after execute issued the access; this
stage picks the addressed bytes, sign- or zero-extends them and produces the value
written to rd, and the RVFI-like record of the instruction (docs/core.md).
"""
from amaranth import C, Cat, Module, Mux, Signal
from spikekal.hw.core.layouts import Halt


def writeback_stage(xm, rdata, rf_write, retire) -> Module:
    """The stage as a module: reads ``xm`` (ExecuteOut) and ``rdata``, drives the register
    file write port ``rf_write`` and the retirement record ``retire``.

    It drives the core's signals directly instead of through ports of its own: each
    copy through a port would cost pysim one more evaluation pass per cycle.
    """
    m = Module()
    order = Signal(64)
    loaded = rdata >> Cat(C(0, 3), xm.mem_addr[:2])
    width = xm.funct3[:2]
    raw = Mux(width == 0, loaded[:8], Mux(width == 1, loaded[:16], loaded[:32]))
    signed = Mux(width == 0, loaded[:8].as_signed(), loaded[:16].as_signed())
    load_value = Mux(~xm.funct3[2] & (width != 2), signed, raw)
    value = Mux(xm.is_load, load_value, xm.result)
    m.d.comb += [
        rf_write.en.eq(xm.rd_write),
        rf_write.addr.eq(xm.rd),
        rf_write.data.eq(value),
        retire.valid.eq(xm.valid),
        retire.order.eq(order),
        retire.pc.eq(xm.pc),
        retire.insn.eq(xm.insn),
        retire.trap.eq((xm.halt != Halt.NONE) & (xm.halt != Halt.EXIT)),
        retire.halt.eq(xm.halt),
        retire.halt_value.eq(xm.halt_value),
        retire.rd_addr.eq(Mux(xm.rd_write, xm.rd, 0)),
        retire.rd_wdata.eq(Mux(xm.rd_write, value, 0)),
        retire.mem_addr.eq(xm.mem_addr),
        retire.mem_rmask.eq(xm.mem_rmask),
        retire.mem_wmask.eq(xm.mem_wmask),
        retire.mem_rdata.eq(Mux(xm.is_load, raw, 0)),
        retire.mem_wdata.eq(xm.mem_wdata),
        retire.mem_size.eq(xm.mem_size),
        retire.nfu.eq(xm.nfu),
        retire.illegal.eq(xm.illegal),
        retire.unit_wait.eq(xm.unit_wait),
    ]
    m.d.sync += order.eq(order + xm.valid)
    return m
