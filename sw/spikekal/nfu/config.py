"""NFUConfig: the one source of the NFU's sizes, field widths, LANES and fixed registers.

The golden model, the ISS, the fixed-point Spike-Kal model and the gateware
generator all take their dimensions from this dataclass. ``fixed`` names configuration
registers whose value is set at elaboration: the gateware holds a constant instead
of a register (a shift by a constant is wiring, not a barrel shifter), and the golden
model gives each of them the range [value, value], so a write of another value is a
clamped write (STATUS.CFG, the value stays), the rule every register already has.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from spikekal.errors import UserError
from spikekal.isa.table import NEURON_SCHEMA, SYNAPSE_SCHEMA, Field, NeuronField, SynapseField

MASK_BITS = 32  # spike masks travel in one 32-bit register

# Row indices of the neuron and synapse fields (``table.NEURON_SCHEMA`` order), bound
# by name so that every model and the gateware share them (plain ints: NumPy indexes
# faster with them than with enum members).
V, I, TR, DEC, BIAS, SPK, CNT = (  # noqa: E741 - I is the input current
    int(NeuronField[name]) for name in ("V", "I", "TR", "DEC", "BIAS", "SPK", "CNT"))
W, E = (int(SynapseField[name]) for name in ("W", "E"))

# field -> (minimum, maximum, extra rule or None, meaning)
_RANGES = {
    "neurons": (1, 4096, None, "neurons in neuron memory"),
    "syn_rows": (1, 4096, None, "synapse memory rows (one per pre neuron of a layer)"),
    "syn_cols": (8, 32, "pow2", "synapse memory columns (post neurons per layer)"),
    "layers": (1, 16, None, "layer descriptors"),
    "lanes": (1, 8, "pow2", "neurons or synapses processed per cycle"),
    "v_bits": (8, 32, None, "signed membrane potential width"),
    "i_bits": (8, 32, None, "signed synaptic current width"),
    "bias_bits": (8, 32, None, "signed injected current width"),
    "trace_bits": (1, 32, None, "unsigned STDP trace width"),
    "dec_bits": (1, 32, None, "unsigned decoder trace width"),
    "cnt_bits": (1, 32, None, "unsigned spike count width"),
    "w_bits": (2, 32, None, "signed weight width"),
    "e_bits": (2, 32, None, "signed eligibility width"),
    "reward_bits": (2, 32, None, "signed reward operand width"),
    "amp_bits": (1, 16, None, "unsigned STDP amplitude width (A_PLUS, A_MINUS)"),
}

# Every LANES an NFU can have: the co-design knob of cycles against area.
LANES = tuple(v for v in range(_RANGES["lanes"][0], _RANGES["lanes"][1] + 1) if not v & (v - 1))


@dataclass(frozen=True)
class NFUConfig:
    """Sizes, field widths and LANES of one NFU instance (defaults: a 64-neuron unit)."""

    neurons: int = 64
    syn_rows: int = 64
    syn_cols: int = 8
    layers: int = 4
    lanes: int = 1
    v_bits: int = 24
    i_bits: int = 24
    bias_bits: int = 24
    trace_bits: int = 16
    dec_bits: int = 16
    cnt_bits: int = 16
    w_bits: int = 16
    e_bits: int = 16
    reward_bits: int = 16
    amp_bits: int = 8
    fixed: tuple[tuple[str, int], ...] = ()   # (register name, value), sorted by name

    def __post_init__(self):
        for f in fields(self):
            if f.name == "fixed":
                continue
            value = getattr(self, f.name)
            lo, hi, rule, meaning = _RANGES[f.name]
            allowed = f"{lo}..{hi}" + (", a power of two" if rule == "pow2" else "")
            if (not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi
                    or (rule == "pow2" and value & (value - 1))):
                raise UserError(f"NFU config {f.name} = {value!r} out of range: "
                                f"{meaning} must be {allowed}")
        object.__setattr__(self, "fixed", _checked_fixed(self))

    def fixed_value(self, name: str) -> int | None:
        """The value register ``name`` is fixed to, or None if it is writable."""
        return dict(self.fixed).get(name)

    @property
    def synapses(self) -> int:
        """Synapses in synapse memory (rows x columns)."""
        return self.syn_rows * self.syn_cols

    @staticmethod
    def signed_range(bits: int) -> tuple[int, int]:
        """(min, max) of a signed field of ``bits`` bits."""
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1

    @staticmethod
    def unsigned_range(bits: int) -> tuple[int, int]:
        """(min, max) of an unsigned field of ``bits`` bits."""
        return 0, (1 << bits) - 1

    def field_bits(self, f: Field) -> int:
        """The width of field ``f`` in this configuration."""
        return f.bits if isinstance(f.bits, int) else getattr(self, f.bits)

    def field_range(self, f: Field) -> tuple[int, int]:
        """(min, max) of field ``f``: its width read as signed or unsigned."""
        bits = self.field_bits(f)
        return self.signed_range(bits) if f.signed else self.unsigned_range(bits)

    def neuron_field_ranges(self) -> list[tuple[int, int]]:
        """(min, max) per neuron field, in the order of ``table.NEURON_FIELDS``."""
        return [self.field_range(f) for f in NEURON_SCHEMA]

    def synapse_field_ranges(self) -> list[tuple[int, int]]:
        """(min, max) per synapse field, in the order of ``table.SYNAPSE_FIELDS``."""
        return [self.field_range(f) for f in SYNAPSE_SCHEMA]


def _checked_fixed(config: NFUConfig) -> tuple[tuple[str, int], ...]:
    """``config.fixed`` in canonical form (sorted by name); each name a writable scalar
    register or a field of one of this configuration's layer descriptors, each value
    inside the register's range."""
    if config.fixed == ():
        return ()
    from spikekal.nfu.registers import index_of, register_map

    try:
        items = [(name, value) for name, value in config.fixed]
    except (TypeError, ValueError):
        raise UserError(f"NFU config fixed = {config.fixed!r}: expected (register name, "
                        "value) pairs") from None
    general = register_map(NFUConfig(**{f.name: getattr(config, f.name) for f in fields(config)
                                        if f.name != "fixed"}))
    seen = set()
    for name, value in items:
        try:
            index = index_of(name) if isinstance(name, str) else -1
        except KeyError:
            index = -1
        reg = general.get(index)
        if reg is None or reg.kind != "rw":
            raise UserError(f"NFU config fixed: {name!r} is not a writable register (a decay "
                            "shift, threshold, amplitude, bound or mode, or a field "
                            f"L0_PRE_BASE .. L{config.layers - 1}_W_BASE of a layer "
                            "descriptor)")
        if (not isinstance(value, int) or isinstance(value, bool)
                or not reg.lo <= value <= reg.hi):
            raise UserError(f"NFU config fixed: {name} = {value!r} out of range: "
                            f"must be {reg.lo}..{reg.hi}")
        if name in seen:
            raise UserError(f"NFU config fixed: {name} given twice")
        seen.add(name)
    return tuple(sorted(items))
