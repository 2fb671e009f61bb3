"""A fixed-point program compiled for the machine: its assembly (``codegen``) and the
program our assembler links from it (``spikekal.toolchain.asm``), the observations in a
table of its data."""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.toolchain.asm import LinkedProgram, assemble
from spikekal.compiler.codegen import Codegen
from spikekal.models.fixedpoint import ir
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE


@dataclass
class Build:
    """A compiled program: the assembly text, the linked program and the fixed-point
    program it came from (the one the golden model runs)."""

    source: str
    linked: LinkedProgram
    program: ir.IntProgram
    ram_size: int = DEFAULT_RAM_SIZE        # the RAM it was linked for (its stack's top)

    @property
    def segments(self) -> list[tuple[int, bytes]]:
        start, data = self.linked.image()
        return [(start, data)]

    @property
    def entry(self) -> int:
        return self.linked.entry

    def sizes(self) -> dict[str, int]:
        """Bytes of code, data (variables and observations) and bss."""
        out = {"text": 0, "data": 0, "bss": 0}
        for s in self.linked.sections:
            kind = "text" if s.kind == "text" else "bss" if s.kind == "bss" else "data"
            out[kind] += s.size
        return out


def compile_program(program: ir.IntProgram, *, no_nfu: bool = False,
                    ram_size: int = DEFAULT_RAM_SIZE, filename: str = "spikekal.s") -> Build:
    """Generate the assembly of ``program`` and link it (``no_nfu``: the NFU instructions
    computed by the software NFU, for the NFU the program was built for, instead)."""
    soft = None
    if no_nfu:
        from spikekal.nfu import software as nfu_soft
        from spikekal.nfu.config import NFUConfig

        soft = nfu_soft.library(program.nfu or NFUConfig())
    source = Codegen(program, soft).emit()
    return Build(source, assemble([(filename, source)], ram_size=ram_size), program, ram_size)
