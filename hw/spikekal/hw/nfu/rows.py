"""Several fields in one memory row, with a write enable per field.

The NFU keeps all neuron fields of a bank in one memory (and the weight and
eligibility of a synapse in another), so an operation reads a whole row at once and
pysim keeps one memory process per bank instead of one per field. The fields sit
side by side, unpadded; the write port has one enable bit per data bit
(``granularity=1``), and ``enable`` spreads one bit per field over its field.
"""
from __future__ import annotations

from amaranth import Cat, Shape, Signal, Value


class PackedRow:
    """The row layout of fields with ``shapes`` (Amaranth shapes), in order, from bit 0."""

    def __init__(self, shapes):
        self.shapes = [Shape.cast(shape) for shape in shapes]
        self.offsets = []
        offset = 0
        for shape in self.shapes:
            self.offsets.append(offset)
            offset += shape.width
        self.width = offset

    def unpack(self, word) -> list[Value]:
        """The fields of a row value, each with its own shape."""
        word = Value.cast(word)
        fields = []
        for offset, shape in zip(self.offsets, self.shapes, strict=True):
            bits = word[offset:offset + shape.width]
            fields.append(bits.as_signed() if shape.signed else bits)
        return fields

    def pack(self, values) -> Value:
        """The row value holding ``values`` (one per field, truncated to the field's width)."""
        return Cat(*[Value.cast(value)[:shape.width]
                     for value, shape in zip(values, self.shapes, strict=True)])

    def enable(self, module, enables) -> Value:
        """The write port's bit enables for one enable per field.

        The field enables are one signal, driven in ``module`` (comb), each bit
        replicated over its field: replicating an expression would make pysim evaluate
        it once per bit, and repeating one bit lets Yosys write a field as one slice,
        so Verilator tests one enable per field, not one per bit."""
        fields = Signal(len(self.shapes), name="field_en")
        module.d.comb += fields.eq(Cat(*enables))
        return Cat(*[fields[k].replicate(shape.width) for k, shape in enumerate(self.shapes)])

    def decode(self, word: int) -> list[int]:
        """The field values of a row read from the simulator (an unsigned integer)."""
        values = []
        for offset, shape in zip(self.offsets, self.shapes, strict=True):
            value = word >> offset & ((1 << shape.width) - 1)
            if shape.signed and value >> (shape.width - 1):
                value -= 1 << shape.width
            values.append(value)
        return values
