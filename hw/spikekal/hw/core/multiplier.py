"""Two-cycle multiplier for mul/mulh/mulhsu/mulhu: partial products, then their sum.

The 33 x 33 signed product of the sign- or zero-extended operands is split at bit 16
into four partial products of at most 17 x 17 bits: one DSP block each on ECP5
(MULT18X18D); on iCE40 one MAC16 (16 x 16) each and a row of soft logic for a 17th
bit. ``start`` in
cycle 0 registers the four products; in cycle 1 ``done`` is high and ``result`` is
their sum's low or high word, until ``ack``. A single-cycle 33 x 33 multiply into the
forwarding register was the core's critical path (48.9 MHz on ECP5-25F).
"""
from amaranth import Cat, Module, Mux, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

SPLIT = 16                # the low part of each operand: unsigned, a whole MAC16 operand
EXTRA_CYCLES = 1          # execute cycles of a multiply beyond the first


class Multiplier(wiring.Component):
    """``start`` registers the partial products of ``a`` and ``b`` for ``funct3`` (mul, mulh,
    mulhsu, mulhu); ``result`` is valid while ``done``; ``ack`` clears it."""

    start: In(1)
    ack: In(1)
    a: In(32)
    b: In(32)
    funct3: In(3)
    done: Out(1)
    result: Out(32)

    def elaborate(self, platform):
        m = Module()
        f = self.funct3
        a = Cat(self.a, self.a[31] & (f[0] ^ f[1])).as_signed()    # mulh, mulhsu: signed a
        b = Cat(self.b, self.b[31] & (f[:2] == 1)).as_signed()     # mulh: signed b
        a_lo, a_hi = a[:SPLIT], a[SPLIT:].as_signed()
        b_lo, b_hi = b[:SPLIT], b[SPLIT:].as_signed()
        parts = {"lo_lo": a_lo * b_lo, "lo_hi": a_lo * b_hi, "hi_lo": a_hi * b_lo,
                 "hi_hi": a_hi * b_hi}
        reg = {name: Signal(Value.cast(v).shape(), name=name) for name, v in parts.items()}
        high = Signal()
        with m.If(self.start):
            m.d.sync += [reg[name].eq(v) for name, v in parts.items()]
            m.d.sync += [high.eq(f[:2] != 0), self.done.eq(1)]
        with m.Elif(self.ack):
            m.d.sync += self.done.eq(0)
        product = (reg["lo_lo"] + ((reg["lo_hi"] + reg["hi_lo"]) << SPLIT)
                   + (reg["hi_hi"] << (2 * SPLIT)))
        m.d.comb += self.result.eq(Mux(high, product[32:64], product[:32]))
        return m
