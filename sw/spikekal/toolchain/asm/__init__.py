"""The assembler: GNU ``as`` syntax for RV32IM + Zicsr + the NFU extension to a linked program."""
from spikekal.toolchain.asm.assembler import assemble
from spikekal.toolchain.asm.diagnostics import AsmError, Diagnostic
from spikekal.toolchain.asm.link import LinkedProgram

__all__ = ["AsmError", "Diagnostic", "LinkedProgram", "assemble"]
