"""The golden NFU's cached plans never change a result: a long-lived NFU, whose plans are
reused and must be dropped when the state or a register changes, against a fresh NFU
(no plans) given the same state before every operation."""
import random

import numpy as np

from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.config import I, SPK, TR, V, W
from spikekal.nfu.registers import index_of

OPS = ("nfu.tick", "nfu.prop", "nfu.elig", "nfu.reward", "nfu.cfgw", "nfu.set.spk", "nfu.set.e")


def fresh_result(config, state, name, rs1, rs2, imm):
    """(result, state after) of one operation on an NFU that has never run anything."""
    nfu = NFUModel(config)
    nfu.state = state.copy()
    row = BY_NAME[name]
    return nfu.execute(row, encode(row, 5, 6, 7, imm), rs1, rs2), nfu.state


def test_reused_plans_equal_fresh_model_on_random_operations():
    """Seed 11: layers with post == syn_cols (in-place eligibilities) and post < syn_cols
    (working copy), registers rewritten between operations."""
    config = NFUConfig(neurons=24, syn_rows=16, syn_cols=8, layers=2)
    rng = random.Random(11)
    nfu = NFUModel(config)
    nfu.configure(K_V=3, K_I=2, K_TR=2, K_DEC=4, K_E=3, V_TH=600, A_TR=90, A_DEC=40,
                  A_PLUS=3, A_MINUS=2, E_SHIFT=2, LR_SHIFT=3)
    nfu.set_layer(0, 0, 6, 6, 8, 0)      # post == syn_cols
    nfu.set_layer(1, 14, 5, 19, 5, 8)    # post < syn_cols
    nfu.state.synapses[W, :13] = np.random.default_rng(11).integers(-300, 500, (13, 8))
    for n in range(24):
        nfu.inject(n, rng.randrange(0, 400))
    registers = [index_of(r) for r in ("K_V", "K_E", "V_TH", "V_REST", "K_IV", "E_SHIFT",
                                       "A_PLUS", "L1_POST_COUNT", "L0_PRE_COUNT")]
    for step in range(600):
        name = rng.choice(OPS)
        rs1, rs2, imm = rng.randrange(2), rng.randrange(1 << 14), 0
        if name == "nfu.tick":
            rs1, rs2 = rng.choice([(0, 14), (14, 10), (0, 24), (3, 40)])
        elif name == "nfu.reward":
            rs1 |= rng.randrange(8) << 8
        elif name == "nfu.cfgw":
            if rng.random() < 0.8:
                continue
            imm, rs1 = rng.choice(registers), rng.randrange(0, 9)
        elif name.startswith("nfu.set."):
            rs1, rs2 = rng.randrange(24), rng.randrange(-50, 50) & 0xFFFF_FFFF
        want, want_state = fresh_result(config, nfu.state, name, rs1, rs2, imm)
        row = BY_NAME[name]
        got = nfu.execute(row, encode(row, 5, 6, 7, imm), rs1, rs2)
        where = f"seed 11 step {step} {name} rs1={rs1} rs2={rs2} imm={imm}"
        assert got == want, where
        assert nfu.state == want_state, where


def test_register_written_directly_in_state_is_seen():
    nfu = NFUModel()
    nfu.configure(V_TH=100, K_V=15)            # V leaks by 1 per tick at these values
    nfu.state.neurons[V, :4] = [50, 100, 101, 150]
    assert nfu.tick(0, 4)[0] == 0b1100
    nfu.state.registers[index_of("V_TH")] = 40      # not through cfg_write
    nfu.state.neurons[V, :4] = [50, 40, 0, 0]
    assert nfu.tick(0, 4)[0] == 0b0001


def test_replaced_state_is_the_one_updated():
    nfu = NFUModel()
    nfu.configure(K_I=1)
    nfu.state.neurons[I, 0] = 64
    nfu.tick(0, 1)
    old = nfu.state
    nfu.state = old.copy()
    nfu.tick(0, 1)
    assert old.neurons[I, 0] == 32 and nfu.state.neurons[I, 0] == 16
    nfu.state.neurons = nfu.state.neurons.copy()   # a new array in the same state object
    nfu.tick(0, 1)
    assert nfu.state.neurons[I, 0] == 8


def test_elig_reads_flags_and_traces_written_after_the_plan():
    nfu = NFUModel(NFUConfig(syn_cols=8))
    nfu.configure(A_PLUS=2, A_MINUS=1, K_E=0)
    nfu.set_layer(0, 0, 2, 2, 3, 0)          # post < syn_cols: working copy
    nfu.elig(0)
    nfu.state.neurons[SPK, :5] = [1, 0, 0, 1, 0]
    nfu.state.neurons[TR, :5] = [10, 20, 3, 4, 5]
    nfu.elig(0)
    assert nfu.state.synapses[1, :2, :4].tolist() == [[-3, 20 - 4, -5, 0], [0, 40, 0, 0]]
