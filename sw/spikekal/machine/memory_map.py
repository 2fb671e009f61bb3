"""The machine's memory map (docs/iss.md, "Machine"), shared by the assembler, ISS, SoC and
firmware headers.

RAM holds code and data; the host device takes console bytes, the exit code and
trace words. Every other address is a bus error.
"""

RAM_BASE = 0x8000_0000
DEFAULT_RAM_SIZE = 256 * 1024
HOST_BASE = 0x1000_0000
HOST_CONSOLE = HOST_BASE + 0x0
HOST_EXIT = HOST_BASE + 0x4
HOST_TRACE = HOST_BASE + 0x8

# The RAM ends at the top of the 32-bit address space at most.
MAX_RAM_SIZE = (1 << 32) - RAM_BASE
_SIZE_SUFFIXES = {"k": 1 << 10, "m": 1 << 20, "g": 1 << 30}


def parse_ram_size(text: str, flag: str = "--ram-size") -> int:
    """A RAM size as every command takes it: bytes, ``0x`` hex, or a ``K``/``M``/``G``
    suffix (``256K``); a positive multiple of 4 of at most MAX_RAM_SIZE (2 GiB)."""
    from spikekal.errors import UserError
    from spikekal.numerals import to_int

    value = text.strip().lower()
    scale = 1
    if value and value[-1] in _SIZE_SUFFIXES:
        value, scale = value[:-1], _SIZE_SUFFIXES[value[-1]]
    try:
        size = to_int(value, 0) * scale
    except ValueError:
        raise UserError(f"{flag} {text!r}: expected a byte count such as 262144, 0x40000 "
                        "or 256K") from None
    if size <= 0 or size % 4 or size > MAX_RAM_SIZE:
        raise UserError(f"{flag} {text}: must be a positive multiple of 4 bytes of at most "
                        f"{MAX_RAM_SIZE // (1 << 30)}G (the RAM at {RAM_BASE:#x} ends at the "
                        "top of the 32-bit address space)")
    return size
