"""NFUConfig validation and the configuration register map derived from it."""
import dataclasses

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
