"""Gateware NFU against the golden model: seeded random operation sequences for every LANES,
result, latency and the whole NFU state compared after every operation."""
import collections
from dataclasses import replace
import os

import pytest

from spikekal.hw.nfu.testbench import Divergence, run_differential, run_gateware
from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint.kernels.network import network_nfu
from spikekal.nfu.random_ops import RandomOps, op
from spikekal.nfu.random_ops import suite_configs as general_configs
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import STATUS_CFG, STATUS_LAYER, STATUS_RANGE, index_of

LANES = (1, 2, 4, 8)
CONFIGS = {0: "default-widths", 1: "narrow-widths", 2: "fixed-shifts", 3: "spikekal",
           4: "fixed-descriptors"}
# descriptor fields fixed in some layers only (PRE_BASE in every one: no memory chunk),
# some of them past a memory or a cap, so that SETUP clips from constant bounds
MIXED_DESCRIPTORS = (("L0_PRE_BASE", 0), ("L1_PRE_BASE", 3), ("L2_PRE_BASE", 30),
                     ("L0_PRE_COUNT", 6), ("L2_PRE_COUNT", 40), ("L1_POST_BASE", 9),
                     ("L0_POST_COUNT", 5), ("L2_W_BASE", 33))
DEFAULT_OPS = 1000      # per configuration: 1,000 each at LANES 1 (Spike-Kal's unit) and 8
SLOW_OPS = 10_000       # 25,000 per LANES with the fixed units' quarters, in CI
SOAK_OPS = 50_000       # 125,000 per LANES, beyond CI's budget: pytest -m soak


def suite_configs(lanes: int) -> list:
    """The differential suites' units (``CONFIGS``): the general ones, Spike-Kal's, and
    one with some descriptor fields fixed."""
    general = general_configs(lanes)
    return [*general, network_nfu(NetworkConfig(n_state=1, n_obs=1), lanes),
            replace(general[0], fixed=MIXED_DESCRIPTORS)]


@pytest.mark.parametrize("lanes, which", [(1, 3), (8, 1), (2, 4)],   # every pair: slow test
                         ids=["1-spikekal", "8-narrow-widths", "2-fixed-descriptors"])
def test_random_sequence_matches_golden(lanes, which):
    config = suite_configs(lanes)[which]
    seed = 100 * which + lanes
    ops = RandomOps(config, seed).sequence(DEFAULT_OPS)
    assert len(run_differential(config, ops, seed=seed)) == DEFAULT_OPS


def test_a_field_fixed_in_one_layer_only_is_picked_by_the_layer():
    """Every field stored in some layer (the memory holds them all) but two of them fixed
    in one layer each: the constant is picked by the layer an operation names."""
    config = replace(general_configs(1)[0], fixed=(("L1_POST_BASE", 9), ("L2_PRE_COUNT", 3)))
    ops = RandomOps(config, 7).sequence(DEFAULT_OPS)
    assert len(run_differential(config, ops, seed=7)) == DEFAULT_OPS


@pytest.mark.parametrize("total", [pytest.param(SLOW_OPS, id="slow", marks=pytest.mark.slow),
                                   pytest.param(SOAK_OPS, id="soak", marks=pytest.mark.soak)])
@pytest.mark.parametrize("which", list(CONFIGS), ids=list(CONFIGS.values()))
@pytest.mark.parametrize("lanes", LANES)
def test_long_random_sequences_match_golden(lanes, which, total):
    config = suite_configs(lanes)[which]
    total //= 4 if which >= 2 else 1        # the fixed units share their datapaths' tests
    done = 0
    for chunk, start in enumerate(range(0, total, 5000)):   # the soak run goes on from the
        size = min(5000, total - start)                      # slow run's seeds
        seed = 10_000 + 1000 * which + 10 * lanes + chunk
        done += len(run_differential(config, RandomOps(config, seed).sequence(size), seed=seed))
    assert done == total


@pytest.mark.parametrize("which", list(CONFIGS))
def test_random_sequences_exercise_every_behaviour(which):
    """The generator is not vacuous: on the golden model its sequences fire neurons, move
    weights, saturate fields and raise every STATUS flag."""
    config = suite_configs(4)[which]
    golden = NFUModel(config)
    seen = collections.Counter()
    lo_w, hi_w = config.signed_range(config.w_bits)
    lo_e, hi_e = config.signed_range(config.e_bits)
    for operation in RandomOps(config, 100 * which + 4).sequence(DEFAULT_OPS):
        before = golden.state.copy()
        value, _cycles = golden.execute(operation.instr, operation.word, operation.rs1,
                                       operation.rs2)
        name = operation.instr.name
        if name == "nfu.tick" and value:
            seen["spiking tick"] += 1
        if name in ("nfu.prop", "nfu.elig", "nfu.reward") and golden.state != before:
            seen[name] += 1
        flags = golden.state.registers[0] & ~before.registers[0]
        for bit, label in ((STATUS_RANGE, "RANGE"), (STATUS_CFG, "CFG"), (STATUS_LAYER, "LAYER")):
            if flags & bit:
                seen[label] += 1
        w, e = golden.state.synapses
        seen["w at a bound"] += int(((w == lo_w) | (w == hi_w)).any())
        seen["e at a bound"] += int(((e == lo_e) | (e == hi_e)).any())
    expected = ["spiking tick", "nfu.prop", "nfu.elig", "nfu.reward", "RANGE", "CFG", "LAYER",
                "w at a bound"]
    if which != 3:          # Spike-Kal's STDP terms are small against its 16-bit e
        expected.append("e at a bound")
    for what in expected:
        assert seen[what] >= 5, (what, seen)


def test_divergence_names_seed_op_field_values_and_writes_vcd():
    """A golden model whose state was tampered with is caught after the first operation."""
    config = suite_configs(1)[0]
    golden = NFUModel(config)
    golden.state.synapses[0, 0, 5] = 1
    ops = [op("nfu.set.w", rs1=6, rs2=20000)]
    with pytest.raises(Divergence) as info:
        run_differential(config, ops, seed=77, golden=golden)
    message = str(info.value)
    assert "seed 77, op 0 (nfu.set.w rs1=0x6 rs2=0x4e20), LANES 1" in message
    assert "synapse w[0, 5]: rtl=0 golden=1" in message
    vcd = message.rsplit("VCD: ", 1)[1]
    assert os.path.getsize(vcd) > 0
    os.remove(vcd)


@pytest.mark.parametrize("lanes", [2, 8])
def test_full_read_of_the_final_state_matches_golden(lanes):
    """The per-op comparison re-reads only memories whose write enable fired; a full read of
    every row after a random sequence must agree with the golden model as well."""
    config = suite_configs(lanes)[1]
    ops = RandomOps(config, 7 + lanes).sequence(400)
    _, final = run_gateware(config, ops)
    golden = NFUModel(config)
    for operation in ops:
        golden.execute(operation.instr, operation.word, operation.rs1, operation.rs2)
    assert final == golden.state


@pytest.mark.parametrize("which", [0, 1])
def test_random_sequences_fire_in_both_reset_modes(which):
    """The generator sets RESET_MODE and changes it: spiking ticks run under both resets."""
    config = suite_configs(4)[which]
    golden = NFUModel(config)
    mode = index_of("RESET_MODE")
    seen = collections.Counter()
    for operation in RandomOps(config, 100 * which + 4).sequence(DEFAULT_OPS):
        value, _ = golden.execute(operation.instr, operation.word, operation.rs1, operation.rs2)
        if operation.instr.name == "nfu.tick" and value:
            seen[golden.state.registers[mode]] += 1
    assert seen[0] >= 5 and seen[1] >= 5, seen
