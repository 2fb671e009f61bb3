"""Integer arithmetic of the NFU, scalar and vectorised: decay, rounding shift, 32-bit views.

Rounding is stated once here. ``leak`` multiplies by (1 - 2^-k) and truncates
towards zero, so every value decays to exactly 0 (no stall at 2^k - 1);
``rshr`` is a right shift rounding to nearest, ties towards +infinity.
"""
from __future__ import annotations

import numpy as np

SIGN_SHIFT = np.array(63, dtype=np.int64)  # x >> 63: -1 for negative int64 x, else 0 (a 0-d
                                           # array: a cheaper ufunc operand than the int 63)


def leak(x, k):
    """x * (1 - 2^-k) truncated towards zero: x - ceil(x / 2^k) for x > 0, else x - floor(x / 2^k).

    Works on Python ints and on NumPy int64 arrays (``k`` may broadcast).
    k = 0 gives 0 (no memory).
    """
    return x - ((x + (x > 0) * ((1 << k) - 1)) >> k)


def leak_inplace(x: np.ndarray, factor, shift, sign: np.ndarray) -> None:
    """``x[...] = leak(x, k)`` in four in-place calls, the form the golden model uses:
    ((x + (x < 0)) * (2^k - 1)) >> k, with x + (x < 0) = x - (x >> 63) (int64).

    ``factor`` = 2^k - 1 and ``shift`` = k broadcast against ``x``; ``sign`` is int64
    scratch of x's shape. Equal to ``leak`` for every int64 x whose product fits 63 bits.
    """
    np.right_shift(x, SIGN_SHIFT, out=sign)
    x -= sign
    x *= factor
    x >>= shift


def rshr(x, k: int):
    """x / 2^k rounded to nearest, ties towards +infinity (floor((x + 2^(k-1)) / 2^k)); k = 0: x."""
    return (x + (1 << (k - 1))) >> k if k else x


def clamp(x: int, lo: int, hi: int) -> int:
    """min(max(x, lo), hi) (so hi wins when lo > hi)."""
    return min(max(x, lo), hi)
