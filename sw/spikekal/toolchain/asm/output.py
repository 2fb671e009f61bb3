"""Output files besides the ELF: raw binary, ``$readmemh`` hex words and a listing."""
from __future__ import annotations

from spikekal.toolchain.asm.link import LinkedProgram
from spikekal.machine.memory_map import RAM_BASE
from spikekal.errors import UserError


def raw_binary(program: LinkedProgram) -> bytes:
    """The loadable bytes from the lowest section address on (bss not included)."""
    return program.image()[1]


def readmemh(program: LinkedProgram, base: int = RAM_BASE) -> str:
    """The image as 32-bit little-endian words, one per line, after ``@index``: the word
    index from ``base`` (what a Verilog ``reg [31:0] mem[]`` starting at ``base`` uses)."""
    start, data = program.image()
    if start % 4 or start < base:
        raise UserError(f"--hex: image start {start:#x} is not a word address at or above "
                        f"{base:#x}")
    data += bytes(-len(data) % 4)
    lines = [f"@{(start - base) // 4:08x}"]
    lines += [f"{int.from_bytes(data[i:i + 4], 'little'):08x}" for i in range(0, len(data), 4)]
    return "\n".join(lines) + "\n"


def listing(program: LinkedProgram) -> str:
    """Address, the words produced, and the source line of every statement."""
    out = []
    for row in program.listing:
        where = f"{row.file}:{row.line}"
        chunks = [row.data[i:i + 4] for i in range(0, len(row.data), 4)] or [b""]
        for n, chunk in enumerate(chunks):
            if len(chunk) == 4:
                word = f"{int.from_bytes(chunk, 'little'):08x}"
            elif chunk:
                word = chunk.hex(" ")
            else:
                word = f"<{row.size} bytes>" if row.size else ""
            source = f"{where:<16} {row.source.strip()}" if n == 0 else ""
            out.append(f"{row.addr + 4 * n:08x}  {word:<11}  {source}".rstrip())
    return "\n".join(out) + "\n"
