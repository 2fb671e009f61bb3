"""Instruction forms: operand lists a mnemonic accepts and the machine instructions they make.

Every table row is a form with its own operand list (so new rows, such as the
NFU's, work without changes here); ``pseudo.py`` adds GNU's extra forms. A form
expands to ``MachineOp``s whose immediates are ``Field``s: expressions evaluated
once every address is known, then range-checked against ``IMM_RANGES``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable

from spikekal.toolchain.asm import operands
from spikekal.isa.encoding import IMM_RANGES
from spikekal.isa.table import INSTRUCTIONS, Instr

# How each operand kind is written: a register, an ``off(reg)`` address, or an expression.
SHAPES = {"rd": "reg", "rs1": "reg", "rs2": "reg", "rs": "reg", "rt": "reg", "mem": "mem"}
PC_RELATIVE = ("btarget", "jtarget")


@dataclass(frozen=True)
class Field:
    """An immediate known only after placement.

    ``mode``: ``value`` (the expression itself), ``pcrel`` (target minus this
    instruction's pc), ``pcrel_hi`` / ``pcrel_lo`` (the auipc / low halves of
    target minus the pc of the expansion's instruction number ``anchor``).
    """

    node: object
    kind: str
    mode: str = "value"
    anchor: int = 0


@dataclass
class MachineOp:
    """One instruction word to encode: a table row and its field values."""

    instr: Instr
    rd: int = 0
    rs1: int | Field = 0
    rs2: int = 0
    imm: int | Field = 0


@dataclass(frozen=True)
class Form:
    """One accepted operand list of a mnemonic and how it expands.

    ``expand(values, const)`` gets the parsed operands by kind name and a
    function giving a constant expression's value now (``li`` needs it).
    """

    mnemonic: str
    kinds: tuple[str, ...]
    expand: Callable = field(compare=False)

    def shape(self, kind: str) -> str:
        return SHAPES.get(kind, "expr")

    @property
    def usage(self) -> str:
        return f"{self.mnemonic} {', '.join(self.kinds)}".rstrip()


def parse_operand(kind: str, op: operands.Operand, names):
    """The value of operand ``op`` for a form slot of ``kind``."""
    shape = SHAPES.get(kind, "expr")
    if shape == "reg":
        return operands.register(op)
    if shape == "mem":
        return operands.memory(op, names)
    if kind == "csr":
        return operands.csr(op, names)
    if kind in ("pred", "succ"):
        return operands.fence_set(op)
    return operands.expression(op, names)


def row_op(instr: Instr, values: dict) -> MachineOp:
    """The MachineOp of a table row from operand values keyed by the row's operand kinds."""
    op = MachineOp(instr)
    for kind in instr.operands:
        value = values[kind]
        if kind in ("rd", "rs1", "rs2"):
            setattr(op, kind, value)
        elif kind == "mem":
            offset, op.rs1 = value
            op.imm = Field(offset, "mem")
        elif kind == "zimm":
            op.rs1 = Field(value, "zimm")
        elif kind == "pred":
            op.imm |= value << 4
        elif kind == "succ":
            op.imm |= value
        elif kind in PC_RELATIVE:
            op.imm = Field(value, kind, "pcrel")
        else:
            op.imm = Field(value, kind)
    return op


def _check_kinds(instr: Instr) -> None:
    """Refuse a row whose operand kinds this assembler cannot place (caught by tests)."""
    known = set(SHAPES) | set(IMM_RANGES) | {"pred", "succ"}
    for kind in instr.operands:
        if kind not in known:
            raise ValueError(f"table row {instr.name!r}: operand kind {kind!r} unknown to the "
                             f"assembler (known: {sorted(known)})")


def table_forms() -> list[Form]:
    """One form per table row, operands exactly as the row lists them."""
    forms = []
    for instr in INSTRUCTIONS:
        _check_kinds(instr)
        forms.append(Form(instr.name, instr.operands,
                          lambda values, const, instr=instr: [row_op(instr, values)]))
    return forms

