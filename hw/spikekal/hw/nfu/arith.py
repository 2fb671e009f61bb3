"""Amaranth expression builders for the NFU's integer arithmetic (see spikekal.nfu.arith).

Amaranth arithmetic widens results, so intermediate values never overflow; only the
final clamp narrows a value to its field.
"""
from __future__ import annotations

from amaranth import Const, Mux


def leak(x, k):
    """x * (1 - 2^-k) truncated towards zero, for a variable shift ``k`` (k = 0 gives 0)."""
    round_up = Mux(x > 0, (Const(1, 1) << k) - 1, 0)
    return x - ((x + round_up) >> k)


def rshr(x, k):
    """x / 2^k rounded to nearest, ties towards +infinity, for a variable shift ``k``."""
    return (x + ((Const(1, 1) << k) >> 1)) >> k


def min_max(x, lo, hi):
    """min(max(x, lo), hi): lo and hi may be constants or signals (hi wins if lo > hi)."""
    raised = Mux(x < lo, lo, x)
    return Mux(raised > hi, hi, raised)
