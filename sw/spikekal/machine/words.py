"""A 32-bit machine word read as a signed or an unsigned number.

Registers, memory words and host-trace words are 32-bit patterns; the models keep them
as Python ints or NumPy arrays and read them one way or the other with these.
"""
from __future__ import annotations

import numpy as np

WORD_MASK = 0xFFFF_FFFF


def signed32(value: int) -> int:
    """The low 32 bits of ``value`` as a two's-complement number."""
    value &= WORD_MASK
    return value - (1 << 32) if value >> 31 else value


def signed32_array(words) -> np.ndarray:
    """Words (signed or unsigned ints) as an int64 array of their signed values."""
    return (np.asarray(words, dtype=np.int64) & WORD_MASK).astype(np.uint32).view(
        np.int32).astype(np.int64)
