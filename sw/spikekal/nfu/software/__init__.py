"""The software NFU: every Xnfu instruction as an RV32IM subroutine, bit for bit as the golden
model.

``library(config)`` is the assembly (GNU ``as`` syntax) of the NFU state in RAM and of
one subroutine ``nfu_soft_<key>`` per NFU instruction row; ``call(key, rd, rs1, rs2,
imm)`` is what a compiler emits in place of one NFU instruction (``--no-nfu`` firmware);
``read_state`` reads the state back as a golden ``NFUState``. Sizes, widths, ranges and
register indices come from ``NFUConfig``, the register map and the field schema, so the
code follows any configuration. Each subroutine mirrors one method of
``spikekal.nfu.reference``. Layout, calling convention and cycle costs:
docs/firmware.md, "Software NFU".

Arithmetic is 32-bit wherever the configuration's ranges guarantee that no intermediate
leaves int32 (the generator checks each one, ``_fits``); otherwise that operation is
generated with 64-bit register pairs, so wide configurations stay exact.
"""
from spikekal.nfu.software.abi import CLOBBERED, PREFIX, ROWS, call, key_of, symbol
from spikekal.nfu.software.library import library
from spikekal.nfu.software.state import read_state

__all__ = ["CLOBBERED", "PREFIX", "ROWS", "call", "key_of", "library", "read_state", "symbol"]
