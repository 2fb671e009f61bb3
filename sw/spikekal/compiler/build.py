"""Compile a scenario's Spike-Kal (or its teacher alone) to firmware: the fixed-point
program, its assembly, and the ELF our assembler links from it."""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.toolchain.asm import Program, assemble
from spikekal.compiler.codegen import Codegen
from spikekal.models.fixedpoint import ir
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE


@dataclass
class Firmware:
    """The compiled program: assembly text, the linked program (``spikekal.toolchain.asm.Program``)
    and the fixed-point program it came from."""

    source: str
    linked: Program
    program: ir.Program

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


def compile_program(program: ir.Program, *, no_nfu: bool = False, nfu_config=None,
                    ram_size: int = DEFAULT_RAM_SIZE, filename: str = "spikekal.s") -> Firmware:
    """Generate the assembly of ``program`` and link it (``no_nfu``: the NFU instructions
    computed by the software library instead)."""
    soft = None
    if no_nfu:
        from spikekal.nfu import software as nfu_soft
        from spikekal.nfu.config import NFUConfig

        soft = nfu_soft.library(nfu_config or NFUConfig())
    source = Codegen(program, soft).emit()
    return Firmware(source, assemble([(filename, source)], ram_size=ram_size), program)
