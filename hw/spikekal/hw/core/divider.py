"""Iterative radix-2 divider for div/divu/rem/remu: one quotient bit per cycle.

It divides magnitudes and fixes the signs at the end; the RISC-V corner cases fall
out of the restoring algorithm (x / 0 = all ones, x % 0 = x) with the quotient's sign
fix suppressed for a zero divisor, and -2^31 / -1 = -2^31, remainder 0.
Latency: ``start`` in cycle 0, 32 steps in cycles 1..32, ``done`` (and the registered
``result``) from cycle 33 until ``ack``.
"""
from amaranth import Cat, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

STEPS = 32
EXTRA_CYCLES = STEPS + 1  # execute cycles of a division beyond the first


class Divider(wiring.Component):
    """``start`` latches the operands; ``result`` is valid while ``done``; ``ack`` clears it.

    ``result`` is a register so that readers see it change only at a clock edge.
    """

    start: In(1)
    ack: In(1)
    dividend: In(32)
    divisor: In(32)
    is_signed: In(1)
    want_rem: In(1)
    busy: Out(1)
    done: Out(1)
    result: Out(32)

    def elaborate(self, platform):
        m = Module()
        quotient = Signal(32)   # holds the dividend's remaining bits, then the quotient
        remainder = Signal(32)
        divisor = Signal(32)
        count = Signal(range(STEPS + 1))
        negate_q = Signal()
        negate_r = Signal()
        want_rem = Signal()

        a_neg = self.is_signed & self.dividend[31]
        b_neg = self.is_signed & self.divisor[31]
        with m.If(self.start):
            m.d.sync += [
                quotient.eq(Mux(a_neg, -self.dividend, self.dividend)),
                divisor.eq(Mux(b_neg, -self.divisor, self.divisor)),
                remainder.eq(0),
                count.eq(STEPS),
                self.busy.eq(1),
                self.done.eq(0),
                negate_q.eq((a_neg ^ b_neg) & (self.divisor != 0)),
                negate_r.eq(a_neg),
                want_rem.eq(self.want_rem),
            ]
        with m.Elif(self.busy):
            shifted = Cat(quotient[31], remainder)        # 33 bits: (r << 1) | next bit
            diff = shifted - divisor                      # 34 bits, top bit = borrow
            fits = ~diff[33]
            next_r = Mux(fits, diff[:32], shifted[:32])
            next_q = Cat(fits, quotient[:31])
            m.d.sync += [
                remainder.eq(next_r),
                quotient.eq(next_q),
                count.eq(count - 1),
            ]
            # one negator for whichever the instruction wants
            value = Mux(want_rem, next_r, next_q)
            negate = Mux(want_rem, negate_r, negate_q)
            with m.If(count == 1):
                m.d.sync += [
                    self.busy.eq(0),
                    self.done.eq(1),
                    self.result.eq(Mux(negate, -value, value)),
                ]
        with m.Elif(self.ack):
            m.d.sync += self.done.eq(0)
        return m
