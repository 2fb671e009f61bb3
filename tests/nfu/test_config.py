"""NFUConfig validation and the configuration register map derived from it."""
import dataclasses
import re

import pytest

from spikekal.errors import UserError
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, index_of, register_map


def test_defaults():
    c = NFUConfig()
    assert (c.neurons, c.syn_rows, c.syn_cols, c.layers, c.lanes) == (64, 64, 8, 4, 1)
    assert c.synapses == 512
    assert c.neuron_field_ranges()[0] == (-(1 << 23), (1 << 23) - 1)
    assert c.neuron_field_ranges()[5] == (0, 1)
    assert c.synapse_field_ranges() == [(-32768, 32767), (-32768, 32767)]


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        NFUConfig().lanes = 2


@pytest.mark.parametrize("lanes", [1, 2, 4, 8])
def test_lanes_accepted(lanes):
    assert NFUConfig(lanes=lanes).lanes == lanes


@pytest.mark.parametrize("field, value, allowed", [
    ("lanes", 3, "1..8, a power of two"),
    ("lanes", 16, "1..8, a power of two"),
    ("lanes", 0, "1..8"),
    ("syn_cols", 12, "8..32, a power of two"),
    ("syn_cols", 64, "8..32"),
    ("neurons", 0, "1..4096"),
    ("neurons", 5000, "1..4096"),
    ("v_bits", 33, "8..32"),
    ("w_bits", 1, "2..32"),
    ("amp_bits", 17, "1..16"),
    ("layers", 17, "1..16"),
    ("lanes", 2.0, "1..8"),
    ("lanes", True, "1..8"),
])
def test_bad_values_name_field_and_range(field, value, allowed):
    with pytest.raises(UserError) as err:
        NFUConfig(**{field: value})
    message = str(err.value)
    assert field in message and allowed in message and repr(value) in message


def test_register_map_ranges_follow_widths():
    regs = register_map(NFUConfig(v_bits=12, w_bits=8, layers=2))
    v_th = regs[index_of("V_TH")]
    assert (v_th.lo, v_th.hi, v_th.reset) == (-2048, 2047, 2047)
    assert (regs[index_of("W_MIN")].reset, regs[index_of("W_MAX")].reset) == (-128, 127)
    assert regs[index_of("K_V")].hi == 15 and regs[index_of("LR_SHIFT")].hi == 31
    assert regs[index_of("NEURONS")].kind == "ro" and regs[0].kind == "w1c"
    layer_indices = sorted(i for i in regs if i >= LAYER_BASE)
    assert layer_indices == [LAYER_BASE + LAYER_STRIDE * layer + k
                             for layer in range(2) for k in range(5)]
    assert index_of("L1_W_BASE") == LAYER_BASE + LAYER_STRIDE + 4
    with pytest.raises(KeyError):
        index_of("NOPE")


def test_fixed_registers_are_canonical_and_take_only_their_value():
    c = NFUConfig(fixed=(("K_V", 15), ("E_SHIFT", 13)))
    assert c.fixed == (("E_SHIFT", 13), ("K_V", 15))        # sorted: one config, one form
    assert c == NFUConfig(fixed=(("K_V", 15), ("E_SHIFT", 13)))
    assert c.fixed_value("K_V") == 15 and c.fixed_value("K_I") is None
    k_v = register_map(c)[index_of("K_V")]
    assert (k_v.lo, k_v.hi, k_v.reset, k_v.fixed) == (15, 15, 15, True)
    assert not register_map(c)[index_of("K_I")].fixed


def test_a_fixed_descriptor_field_takes_only_its_value_in_its_own_layer():
    c = NFUConfig(fixed=(("L1_POST_BASE", 9),))
    post_base = register_map(c)[index_of("L1_POST_BASE")]
    assert (post_base.lo, post_base.hi, post_base.reset, post_base.fixed) == (9, 9, 9, True)
    other = register_map(c)[index_of("L0_POST_BASE")]
    assert (other.lo, other.hi, other.reset, other.fixed) == (0, 0xFFFF, 0, False)


@pytest.mark.parametrize("fixed, message", [
    ((("STATUS", 0),), "'STATUS' is not a writable register"),
    ((("NEURONS", 64),), "'NEURONS' is not a writable register"),
    ((("L4_PRE_BASE", 1),), "'L4_PRE_BASE' is not a writable register (a decay shift, "
                            "threshold, amplitude, bound or mode, or a field L0_PRE_BASE .. "
                            "L3_W_BASE of a layer descriptor)"),
    ((("L0_PRE_BASE", 1 << 16),), "L0_PRE_BASE = 65536 out of range: must be 0..65535"),
    ((("NOPE", 1),), "'NOPE' is not a writable register"),
    ((("K_V", 16),), "K_V = 16 out of range: must be 0..15"),
    ((("V_TH", 1 << 23),), "V_TH = 8388608 out of range"),
    ((("K_V", 1), ("K_V", 2)), "K_V given twice"),
    ((("K_V", True),), "K_V = True out of range"),
    (5, "expected (register name, value) pairs"),
])
def test_bad_fixed_registers_name_the_register(fixed, message):
    with pytest.raises(UserError, match=re.escape(message)):
        NFUConfig(fixed=fixed)
