"""The NFU's internal operation code and its decoder, derived from the ISA table's NFU rows.

``Op`` has one member per operation key (``table.NFU_OPS``, the rows' ``extra["op"]``),
numbered in table order; field-access operations carry the field number separately.
"""
from __future__ import annotations

import types
from typing import Any

from amaranth import Module
from amaranth.lib import enum

from spikekal.hw.core.decoder import pattern
from spikekal.isa.table import NEURON_FIELDS, NFU as NFU_ROWS, NFU_OPS, SYNAPSE_FIELDS


def _op_body(namespace):
    namespace["__module__"] = __name__
    namespace["__doc__"] = "What the unit is doing: one member per ``table.NFU_OPS`` key."
    namespace.update({op.upper(): code for code, op in enumerate(NFU_OPS)})


# Members made from the table at import, which a type checker cannot see.
Op: Any = types.new_class("Op", (enum.Enum,), {"shape": 4}, _op_body)


def row_op(row) -> tuple[Any, int]:
    """(operation: an ``Op`` member, field number) of one NFU table row."""
    op = row.extra["op"]
    if op in ("get_n", "set_n"):
        return Op[op.upper()], NEURON_FIELDS.index(row.extra["field"])
    if op in ("get_s", "set_s"):
        return Op[op.upper()], SYNAPSE_FIELDS.index(row.extra["field"])
    return Op[op.upper()], 0


def decode_into(m: Module, insn, op, field) -> None:
    """Drive ``op`` and ``field`` (comb) from instruction word ``insn``; non-NFU words give TICK."""
    with m.Switch(insn):
        for row in NFU_ROWS:
            row_code, row_field = row_op(row)
            with m.Case(pattern(row)):
                m.d.comb += [op.eq(row_code), field.eq(row_field)]
