"""PackedRow: field placement, packing, bit enables and decoding, on hand-worked rows."""
import re

from amaranth import Const, Module, signed, unsigned
from amaranth.sim import Simulator

from spikekal.hw.nfu.rows import PackedRow

ROW = PackedRow([signed(4), unsigned(3), unsigned(1)])   # bits 0-3, 4-6, 7


def test_fields_sit_side_by_side_from_bit_0():
    assert ROW.offsets == [0, 4, 7] and ROW.width == 8


def test_pack_truncates_each_field_to_its_width():
    # -3 = 0b1101 in 4 bits, 5 = 0b101, 1: 0b1_101_1101; 13 -> 0b101 (3 bits)
    assert Const.cast(ROW.pack([Const(-3, signed(8)), Const(5, 8), Const(1, 1)])).value == 0xDD
    assert Const.cast(ROW.pack([Const(0, 4), Const(13, 4), Const(0, 1)])).value == 0b101 << 4


def evaluate(*values, module=None):
    """The simulator's values of expressions (of signals that ``module`` drives)."""
    got = []

    async def read(ctx):
        got.extend(ctx.get(v) for v in values)

    sim = Simulator(module or Module())
    sim.add_testbench(read)
    sim.run()
    return got


def test_enable_spreads_one_bit_over_its_field():
    m = Module()
    on_off_on = ROW.enable(m, [Const(1, 1), Const(0, 1), Const(1, 1)])
    off_on_off = ROW.enable(m, [Const(0, 1), Const(1, 1), Const(0, 1)])
    assert len(on_off_on) == ROW.width
    assert evaluate(on_off_on, off_on_off, module=m) == [0b1000_1111, 0b0111_0000]


def test_a_field_is_written_as_one_slice_in_verilog():
    # one enable per field, not per bit: Verilator then tests 3 enables, not 8
    from amaranth.back import verilog
    from amaranth.lib.memory import Memory

    m = Module()
    m.submodules.mem = mem = Memory(shape=ROW.width, depth=4, init=[])
    write = mem.write_port(granularity=1)
    m.d.comb += write.en.eq(ROW.enable(m, [write.addr[0], write.addr[1], ~write.addr[0]]))
    text = verilog.convert(m, ports=[write.addr, write.data], emit_src=False)
    written = re.findall(r"mem\[[^]]+\]\[(\d+):(\d+)\] <=", text)
    assert sorted(written) == [("3", "0"), ("6", "4"), ("7", "7")]


def test_decode_sign_extends_signed_fields():
    assert ROW.decode(0xDD) == [-3, 5, 1]
    assert ROW.decode(0x07) == [7, 0, 0]
    assert ROW.decode(0x08) == [-8, 0, 0]


def test_unpack_gives_each_field_its_shape_and_value():
    fields = ROW.unpack(Const(0xDD, 8))
    assert [f.shape() for f in fields] == [signed(4), unsigned(3), unsigned(1)]
    assert evaluate(*fields) == [-3, 5, 1]
