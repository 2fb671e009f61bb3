"""The machine's memory map (overview.md), shared by the assembler, ISS, SoC and firmware headers.

RAM holds code and data; the host device takes console bytes, the exit code and
trace words. Every other address is a bus error.
"""

RAM_BASE = 0x8000_0000
DEFAULT_RAM_SIZE = 256 * 1024
HOST_BASE = 0x1000_0000
HOST_CONSOLE = HOST_BASE + 0x0
HOST_EXIT = HOST_BASE + 0x4
HOST_TRACE = HOST_BASE + 0x8
