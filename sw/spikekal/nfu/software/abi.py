"""The software NFU's calling convention: the subroutine of each NFU instruction row, the
registers a call may change, and the instruction sequence a compiler emits in place of one
NFU instruction (``call``)."""
from __future__ import annotations

from spikekal.isa.table import NFU as NFU_ROWS, REGISTERS, Instr
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE

PREFIX = "nfu_soft_"
CLOBBERED = ("ra", "t0", "t1", "t2", "t3", "t4", "t5", "t6",
             "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7")
"""Registers a ``call`` sequence may change: ``ra`` (the call) and every caller-saved one."""


def key_of(row: Instr) -> str:
    """The subroutine key of an NFU row: its operation (``tick``, ``cfgw``) or, for field
    access, ``get_<field>`` / ``set_<field>``."""
    return row.name.removeprefix("nfu.").replace(".", "_")


ROWS: dict[str, Instr] = {key_of(row): row for row in NFU_ROWS}
"""Subroutine key -> the NFU instruction row it implements."""


def symbol(key: str) -> str:
    """The subroutine implementing NFU row ``key``: ``nfu_soft_<key>``."""
    return PREFIX + key


def call(key: str, rd: str | None, rs1: str, rs2: str, imm: int | None = None) -> list[str]:
    """The instruction lines replacing one NFU instruction ``key`` (e.g. ``"tick"``,
    ``"get_dec"``) with these registers: a0 = rs1 (cfgr/cfgw: a0 = rs1, a1 = imm), a1 =
    rs2, ``call nfu_soft_<key>``, rd = a0. Operands the row does not have are ignored
    (pass ``"zero"``). Clobbers ``CLOBBERED`` (ra and every caller-saved register),
    keeps the others (s0-s11, sp, gp, tp); the subroutines use no stack.
    """
    row = ROWS.get(key)
    if row is None:
        raise ValueError(f"no NFU operation {key!r}; known: {', '.join(ROWS)}")
    ops = row.operands
    if rd is not None and "rd" not in ops:
        raise ValueError(f"nfu.{key} writes no register (rd={rd!r})")
    if "imm" in ops and (imm is None or not -2048 <= imm <= 2047):
        raise ValueError(f"nfu.{key} needs a 12-bit register index, got {imm!r}")
    src0 = rs1 if "rs1" in ops else None
    src1 = rs2 if "rs2" in ops else None
    n0 = None if src0 is None else _register(src0)
    n1 = None if src1 is None else _register(src1)
    a0, a1 = REGISTERS["a0"], REGISTERS["a1"]
    lines = []
    if n0 == a1 and n1 == a0:
        lines += ["mv t0, a0", "mv a0, a1", "mv a1, t0"]
    elif n1 == a0:                       # a1 first, before a0 is overwritten
        lines.append("mv a1, a0")
        if src0 is not None:
            lines.append(_move("a0", src0))
    else:
        if src0 is not None and n0 != a0:
            lines.append(_move("a0", src0))
        if src1 is not None and n1 != a1:
            lines.append(_move("a1", src1))
    if "imm" in ops:
        lines.append(f"li a1, {imm}")
    lines.append(f"call {symbol(key)}")
    if rd is not None and _register(rd) not in (0, a0):
        lines.append(f"mv {rd}, a0")
    return lines


def _register(name: str) -> int:
    if name not in REGISTERS:
        raise ValueError(f"unknown register {name!r}")
    return REGISTERS[name]


def _move(dest: str, source: str) -> str:
    return f"li {dest}, 0" if _register(source) == 0 else f"mv {dest}, {source}"


def cfg_words(c: NFUConfig) -> int:
    """Words of nfu_soft_cfg: one per register index."""
    return LAYER_BASE + LAYER_STRIDE * c.layers


