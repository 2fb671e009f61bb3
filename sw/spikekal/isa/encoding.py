"""Packing and unpacking instruction words by format (RISC-V unprivileged spec, ch. 2).

``encode`` builds a word from a table row and operand values; ``fields`` takes
a word apart into every field its format has, immediates sign-extended. The
assembler, disassembler and ISS all use these, so there is one bit layout.
"""
from __future__ import annotations

from spikekal.isa.table import Instr

# Immediate ranges per operand kind: (min, max, required alignment).
IMM_RANGES = {
    "imm": (-2048, 2047, 1),
    "mem": (-2048, 2047, 1),
    "shamt": (0, 31, 1),
    "btarget": (-4096, 4094, 2),
    "jtarget": (-(1 << 20), (1 << 20) - 2, 2),
    "uimm": (0, (1 << 20) - 1, 1),
    "csr": (0, 0xFFF, 1),
    "zimm": (0, 31, 1),
}


def sext(value: int, bits: int) -> int:
    """Sign-extend the low ``bits`` of ``value``."""
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >> (bits - 1) else value


def encode(instr: Instr, rd: int = 0, rs1: int = 0, rs2: int = 0, imm: int = 0) -> int:
    """The 32-bit word for ``instr`` with these register numbers and immediate.

    ``imm`` is the value the format carries: the byte offset for B/J, the
    20-bit field for U, the shift amount for shifts, the CSR number in I-type
    CSR rows (whose ``rs1`` slot holds the register or zimm). Range checks are
    the caller's job (see ``IMM_RANGES``); bits beyond the field are dropped.
    """
    word = instr.match
    fmt = instr.fmt
    if fmt == "R":
        return word | rd << 7 | rs1 << 15 | rs2 << 20
    if fmt == "I":
        if instr.funct12 is not None:
            return word
        if instr.funct7 is not None:  # shifts: imm[11:5] fixed by the row
            return word | rd << 7 | rs1 << 15 | (imm & 0x1F) << 20
        return word | rd << 7 | rs1 << 15 | (imm & 0xFFF) << 20
    if fmt == "S":
        return word | (imm & 0x1F) << 7 | rs1 << 15 | rs2 << 20 | (imm >> 5 & 0x7F) << 25
    if fmt == "B":
        return (word | (imm >> 11 & 1) << 7 | (imm >> 1 & 0xF) << 8 | rs1 << 15 | rs2 << 20
                | (imm >> 5 & 0x3F) << 25 | (imm >> 12 & 1) << 31)
    if fmt == "U":
        return word | rd << 7 | (imm & 0xFFFFF) << 12
    if fmt == "J":
        return (word | rd << 7 | (imm >> 12 & 0xFF) << 12 | (imm >> 11 & 1) << 20
                | (imm >> 1 & 0x3FF) << 21 | (imm >> 20 & 1) << 31)
    raise ValueError(f"unknown format {fmt!r}")


def imm_i(word: int) -> int:
    return sext(word >> 20, 12)


def imm_s(word: int) -> int:
    return sext((word >> 25) << 5 | (word >> 7 & 0x1F), 12)


def imm_b(word: int) -> int:
    return sext((word >> 31 & 1) << 12 | (word >> 7 & 1) << 11 | (word >> 25 & 0x3F) << 5
                | (word >> 8 & 0xF) << 1, 13)


def imm_u(word: int) -> int:
    """The 20-bit U field, unsigned (the value written as ``lui rd, VALUE``)."""
    return word >> 12 & 0xFFFFF


def imm_j(word: int) -> int:
    return sext((word >> 31 & 1) << 20 | (word >> 12 & 0xFF) << 12 | (word >> 20 & 1) << 11
                | (word >> 21 & 0x3FF) << 1, 21)


def fields(word: int) -> dict[str, int]:
    """Every field of ``word`` under every format; callers pick what their row uses."""
    return {
        "opcode": word & 0x7F,
        "rd": word >> 7 & 0x1F,
        "funct3": word >> 12 & 0x7,
        "rs1": word >> 15 & 0x1F,
        "rs2": word >> 20 & 0x1F,
        "funct7": word >> 25 & 0x7F,
        "imm_i": imm_i(word),
        "imm_s": imm_s(word),
        "imm_b": imm_b(word),
        "imm_u": imm_u(word),
        "imm_j": imm_j(word),
        "csr": word >> 20 & 0xFFF,
    }
