"""The NFU's internal operation code and its decoder, derived from the ISA table's NFU rows."""
from __future__ import annotations

from amaranth import Module
from amaranth.lib import enum

from spikekal.isa.table import NEURON_FIELDS, NFU as NFU_ROWS, SYNAPSE_FIELDS


class Op(enum.Enum, shape=4):
    """What the unit is doing; field-access ops carry the field number separately."""

    TICK = 0
    PROP = 1
    ELIG = 2
    REWARD = 3
    INJECT = 4
    CLEAR = 5
    GET_N = 6
    SET_N = 7
    GET_S = 8
    SET_S = 9
    CFGR = 10
    CFGW = 11


_COMPUTE = {"nfu.tick": Op.TICK, "nfu.prop": Op.PROP, "nfu.elig": Op.ELIG,
            "nfu.reward": Op.REWARD, "nfu.inject": Op.INJECT, "nfu.clear": Op.CLEAR,
            "nfu.cfgr": Op.CFGR, "nfu.cfgw": Op.CFGW}


def row_op(row) -> tuple[Op, int]:
    """(operation, field number) of one NFU table row."""
    if row.name in _COMPUTE:
        return _COMPUTE[row.name], 0
    getter = row.name.startswith("nfu.get.")
    if row.extra["group"] == "neuron":
        return (Op.GET_N if getter else Op.SET_N), NEURON_FIELDS.index(row.extra["field"])
    return (Op.GET_S if getter else Op.SET_S), SYNAPSE_FIELDS.index(row.extra["field"])


def pattern(row) -> str:
    """The row's fixed bits as an Amaranth case pattern (MSB first, '-' = don't care)."""
    return "".join(("1" if row.match >> b & 1 else "0") if row.mask >> b & 1 else "-"
                   for b in range(31, -1, -1))


def decode_into(m: Module, insn, op, field) -> None:
    """Drive ``op`` and ``field`` (comb) from instruction word ``insn``; non-NFU words give TICK."""
    with m.Switch(insn):
        for row in NFU_ROWS:
            row_code, row_field = row_op(row)
            with m.Case(pattern(row)):
                m.d.comb += [op.eq(row_code), field.eq(row_field)]
