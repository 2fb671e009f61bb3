"""Cycles per Spike-Kal tick of the 14-neuron linear network: the latency model (hand-worked
from docs/isa.md) and the gateware agree tick by tick, for every LANES."""
from dataclasses import replace

import pytest

from spikekal.hw.nfu.linear import measured_tick_cycles, tick_cycles
from spikekal.nfu.config import NFUConfig


@pytest.mark.parametrize("lanes, base, per_spike", [(1, 76, 8), (2, 45, 4), (4, 30, 2), (8, 22, 1)])
def test_model_is_the_documented_formula(lanes, base, per_spike):
    # (6 + ceil(14/L)) + (3 + s * ceil(8/L)) + (5 + 6 * ceil(8/L))
    for spikes in range(7):
        assert tick_cycles(lanes, spikes) == base + per_spike * spikes


@pytest.mark.parametrize("lanes", [1, 2, 4, 8])
def test_gateware_meets_the_model_every_tick(lanes):
    pairs = measured_tick_cycles(replace(NFUConfig(), lanes=lanes), steps=1, ticks=8)
    assert len(pairs) == 8
    assert len({spikes for spikes, _ in pairs}) >= 2        # the spike count really varies
    assert [cycles for _, cycles in pairs] == [tick_cycles(lanes, s) for s, _ in pairs]
