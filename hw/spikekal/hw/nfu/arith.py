"""Amaranth expression builders for the NFU's integer arithmetic (see spikekal.nfu.arith).

Amaranth arithmetic widens results, so intermediate values never overflow; only the
final clamp narrows a value to its field. A shift amount is either a Python ``int``
(a register fixed at elaboration: the shift is wiring) or a signal (a barrel
shifter). Each builder is one carry chain after the shift, so that a pipeline stage
can hold one of them:

- ``leak(x, k) = x - (x >> k) - c``, c = 1 when x > 0 and its low k bits are not all
  zero (the rounding of ``x - ceil(x / 2^k)``; for x <= 0 the arithmetic shift floors);
- ``rshr(x, k) = (x >> k) + x[k - 1]`` (``round_bit``: rounding to nearest, ties up),
  the rounding bit a carry-in of the adder that uses it.
"""
from __future__ import annotations

from amaranth import Cat, Const, Mux, Shape, Value


def _static(k) -> bool:
    return isinstance(k, int)


def low_bits_nonzero(x, k):
    """Whether bits [0, k) of ``x`` are not all zero (k = 0: false)."""
    x = Value.cast(x)
    if _static(k):
        return x[:k].any() if k else Const(0, 1)
    mask = ((Const(1, 1) << k) - 1)[:len(x)]
    return (x & mask).any()


def leak_borrow(x, k):
    """The 1 that ``leak`` subtracts beyond ``x >> k``: x > 0 with nonzero low k bits."""
    x = Value.cast(x)
    positive = ~x[-1] if x.shape().signed else Const(1, 1)
    return positive & low_bits_nonzero(x, k)


def minus(a, b, borrow):
    """a - b - borrow as one adder: a + ~b + ~borrow (``borrow`` is one bit; ~b = -b - 1
    once b is read as signed)."""
    b = Value.cast(b)
    if not b.shape().signed:
        b = Cat(b, Const(0, 1)).as_signed()
    return a + ~b + ~Value.cast(borrow)[0]


def leak(x, k):
    """x * (1 - 2^-k) truncated towards zero (k = 0 gives 0). For an unsigned x and a fixed
    k that is ((x << k) - x) >> k: one subtraction, no borrow to fold in."""
    x = Value.cast(x)
    if _static(k) and not x.shape().signed:
        return ((x << k) - x) >> k
    return minus(x, x >> k, leak_borrow(x, k))


def round_bit(x, k):
    """Bit k - 1 of ``x`` (0 for k = 0): what rounding to nearest adds to ``x >> k``."""
    x = Value.cast(x)
    sign = x[-1] if x.shape().signed else Const(0, 1)
    if _static(k):
        return Const(0, 1) if k == 0 else x[k - 1] if k <= len(x) else sign
    # bit k - 1 of x sign-extended far enough for every k
    extended = Cat(Const(0, 1), x, sign.replicate(max(0, 2 ** len(k) - len(x))))
    return extended.bit_select(k, 1)


def rshr(x, k):
    """x / 2^k rounded to nearest, ties towards +infinity (k = 0: x)."""
    return (Value.cast(x) >> k) + round_bit(x, k)


def below(x, n: int):
    """x < n for a constant n >= 1 (x unsigned): a zero test of the bits above n's and a
    compare of the rest, not a carry chain over all of x."""
    x = Value.cast(x)
    width = (n - 1).bit_length()
    if width >= len(x):
        return x < n
    high_zero = ~x[width:].any()
    return high_zero if n == 1 << width else high_zero & (x[:width] < n)


def min_max(x, lo, hi):
    """min(max(x, lo), hi): lo and hi may be constants or signals (hi wins if lo > hi)."""
    raised = Mux(x < lo, lo, x)
    return Mux(raised > hi, hi, raised)


def saturate(x, shape):
    """``x`` clamped to the range of ``shape`` (a signed or unsigned field), by looking at
    the bits above the field instead of comparing: no carry chain."""
    return saturate_fits(x, shape)[0]


def saturate_fits(x, shape):
    """(``saturate(x, shape)``, whether x was in range already)."""
    x = Value.cast(x)
    shape = Shape.cast(shape)
    width, signed = shape.width, shape.signed
    if signed:
        if x.shape().signed:
            top = x[width - 1:]
            fits = top.all() | ~top.any()
            negative = x[-1]
        else:
            fits = ~x[width - 1:].any()
            negative = Const(0, 1)
        limit = Mux(negative, Const(-(1 << (width - 1)), shape), Const((1 << (width - 1)) - 1,
                                                                       shape))
    else:
        negative = x[-1] if x.shape().signed else Const(0, 1)
        fits = ~x[width:].any() & ~negative if len(x) > width else ~negative
        limit = Mux(negative, Const(0, shape), Const((1 << width) - 1, shape))
    x_signed = x.shape().signed
    if (len(x) <= width and x_signed == signed) or (signed and len(x) < width):
        return x, Const(1, 1)            # every value of x is in range
    body = x[:width].as_signed() if signed else x[:width]
    return Mux(fits, body, limit), fits
