"""32-bit register values read as signed numbers (the tests' own, not the package's)."""

M32 = 0xFFFF_FFFF


def signed32(x: int) -> int:
    """The low 32 bits of ``x`` as a two's-complement number."""
    x &= M32
    return x - (1 << 32) if x >> 31 else x
