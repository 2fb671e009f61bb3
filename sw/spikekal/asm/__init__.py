"""The assembler: GNU ``as`` syntax for RV32IM + Zicsr + the NFU extension to a linked program."""
from spikekal.asm.assembler import assemble
from spikekal.asm.diagnostics import AsmError, Diagnostic
from spikekal.asm.link import Program

__all__ = ["AsmError", "Diagnostic", "Program", "assemble"]
