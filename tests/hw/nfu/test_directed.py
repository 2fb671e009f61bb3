"""Directed NFU cases on the gateware, for every LANES: hand-worked results (saturation at both
bounds, decay and rounding, spike masks, maximum counts, back-to-back dependencies, operands
out of range) checked by value, and the whole state checked against the golden model."""
import math
from fractions import Fraction

import pytest

from tests.support.lanes import LANES
from spikekal.hw.nfu.testbench import run_differential
from spikekal.nfu.random_ops import op, suite_configs
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, index_of

WORD = 0xFFFFFFFF
VMAX, VMIN = (1 << 23) - 1, -(1 << 23)


def cfgw(name, value):
    return op("nfu.cfgw", rs1=value, imm=index_of(name))


def layer(number, pre_base, pre_count, post_base, post_count, w_base):
    base = LAYER_BASE + LAYER_STRIDE * number
    return [op("nfu.cfgw", rs1=v, imm=base + k)
            for k, v in enumerate((pre_base, pre_count, post_base, post_count, w_base))]


def run_steps(config, steps):
    """Run (operation, expected rd or None) steps; compare state with golden; check rd values."""
    ops = [s[0] for s in steps]
    results = run_differential(config, ops, seed=f"directed-L{config.lanes}")
    for k, ((operation, want), (value, _)) in enumerate(zip(steps, results, strict=True)):
        if want is not None:
            assert value == want & WORD, (k, str(operation), value, want & WORD)
    return results


def cycles_of(name, steps, results):
    """Cycles of every step running instruction ``name``, in order."""
    return [c for (o, _), (_, c) in zip(steps, results, strict=True) if o.instr.name == name]


def no_check(ops):
    return [(o, None) for o in ops]


def small(lanes):
    return NFUConfig(neurons=40, syn_rows=36, syn_cols=8, layers=2, lanes=lanes)


def leak(x, k):
    """x * (1 - 2^-k) truncated towards zero (docs/isa.md), from exact rationals."""
    step = Fraction(x, 1 << k)
    return x - (math.ceil(step) if x > 0 else math.floor(step))


def rshr(x, k):
    """x / 2^k rounded to nearest, ties towards +infinity."""
    return math.floor(Fraction(x, 1 << k) + Fraction(1, 2)) if k else x


@pytest.mark.parametrize("lanes", LANES)
def test_saturation_at_both_bounds(lanes):
    """Narrow fields: v [-512, 511], i [-256, 255], bias [-128, 127], tr [0, 31], dec [0, 15],
    cnt [0, 7], w [-32, 31], e [-16, 15], reward [-8, 7], amplitudes [0, 7]."""
    config = suite_configs(lanes)[1]
    setup = [cfgw(n, v) for n, v in (("K_V", 15), ("K_I", 15), ("K_TR", 15), ("K_DEC", 15),
                                     ("K_E", 15), ("V_TH", 511), ("V_RESET", -5), ("A_TR", 31),
                                     ("A_DEC", 15), ("A_PLUS", 7), ("A_MINUS", 7))]
    setup += layer(0, 0, 4, 4, 8, 0)
    steps = no_check(setup) + [
        (op("nfu.inject", 0, 1000), None), (op("nfu.get.bias", 0, rd=1), 127),
        (op("nfu.inject", 1, -1000), None), (op("nfu.get.bias", 1, rd=1), -128),
        (op("nfu.set.v", 0, 510), None), (op("nfu.set.v", 1, -510), None),
        # n0: 509 + 127 saturates at 511 >= V_TH: spike, reset; n1: -509 - 128 -> -512
        (op("nfu.tick", 0, 2, rd=3), 0b01),
        (op("nfu.get.v", 0, rd=1), -5), (op("nfu.get.v", 1, rd=1), -512),
        (op("nfu.get.tr", 0, rd=1), 31), (op("nfu.get.dec", 0, rd=1), 15),
        (cfgw("V_TH", 100), None),
        *[(op("nfu.tick", 0, 1, rd=3), 1) for _ in range(8)],
        (op("nfu.get.cnt", 0, rd=1), 7), (op("nfu.get.tr", 0, rd=1), 31),
        (op("nfu.get.dec", 0, rd=1), 15),
        # weights: column 0 all at the upper bound, column 1 saturating writes, column 2 mixed
        *[(op("nfu.set.w", row * 16, 31), None) for row in range(4)],
        *[(op("nfu.set.w", row * 16 + 1, -100), None) for row in range(4)],
        *[(op("nfu.set.w", row * 16 + 2, v), None) for row, v in enumerate((31, 31, -32, -32))],
        (op("nfu.get.w", 1, rd=1), -32),
        (op("nfu.set.i", 4, 250), None), (op("nfu.set.i", 5, -200), None),
        (op("nfu.set.i", 6, 250), None),
        (op("nfu.prop", 0, 0b1111), None),
        (op("nfu.get.i", 4, rd=1), 255),     # 250 + 124 saturates
        (op("nfu.get.i", 5, rd=1), -256),    # -200 - 128 saturates
        (op("nfu.get.i", 6, rd=1), 248),     # exact sum saturated once: 250 + 62 - 64
        # eligibility: pre 0 (spiked, tr 31) against post 4 (spk) and post 5 (tr 31)
        (op("nfu.set.spk", 4, 7), None), (op("nfu.get.spk", 4, rd=1), 1),
        (op("nfu.set.tr", 5, 31), None),
        (op("nfu.elig", 0), None),
        (op("nfu.get.e", 0, rd=1), 15),      # +7 * 31 saturates high
        (op("nfu.get.e", 1, rd=1), -16),     # -7 * 31 saturates low
        # reward with bounds [-20, 20], R saturated to 7
        (cfgw("W_MIN", -20), None), (cfgw("W_MAX", 20), None),
        (op("nfu.reward", 0 << 8, 100), None), (op("nfu.get.w", 0, rd=1), 20),
        (op("nfu.reward", 1 << 8, 7), None), (op("nfu.get.w", 1, rd=1), -20),
    ]
    run_steps(config, steps)


@pytest.mark.parametrize("lanes", LANES)
def test_reset_by_subtraction_and_its_saturation(lanes):
    """RESET_MODE 1 on the gateware: V' - (V_TH - V_RESET), V_RESET at threshold, the upper
    clamp (V' clamped first), and mode 0 again (K_V = K_I = 0: V' = V_REST + bias)."""
    def v(n):
        return op("nfu.get.v", rs1=n, rd=5)
    steps = no_check([cfgw("RESET_MODE", 1), cfgw("V_TH", 100), cfgw("V_RESET", -10),
                      op("nfu.inject", rs1=0, rs2=123), op("nfu.inject", rs1=1, rs2=100),
                      op("nfu.inject", rs1=2, rs2=99)])
    steps += [(op("nfu.tick", rs1=0, rs2=3, rd=5), 0b011), (v(0), 13), (v(1), -10), (v(2), 99)]
    steps += no_check([cfgw("V_REST", VMAX), cfgw("V_TH", VMAX - 100), cfgw("V_RESET", VMAX - 200),
                       op("nfu.inject", rs1=3, rs2=VMAX)])
    steps += [(op("nfu.tick", rs1=3, rs2=1, rd=5), 1), (v(3), VMAX - 100)]
    steps += [(cfgw("RESET_MODE", 0), None), (op("nfu.tick", rs1=3, rs2=1, rd=5), 1),
              (v(3), VMAX - 200)]
    steps += [(cfgw("RESET_MODE", 2), None),
              (op("nfu.cfgr", imm=index_of("RESET_MODE"), rd=5), 1),   # clamped to 0..1
              (op("nfu.cfgr", imm=0, rd=5), 2)]                        # STATUS.CFG
    run_steps(small(lanes), steps)


@pytest.mark.parametrize("lanes", LANES)
def test_decay_and_rounding_small_and_large(lanes):
    config = small(lanes)
    values = [1, -1, 3, -3, VMAX, VMIN, 2, -2]
    steps = no_check([cfgw("K_V", 1), cfgw("K_I", 1), cfgw("K_IV", 1), cfgw("K_TR", 1),
                      cfgw("K_DEC", 1)])
    steps += no_check([op("nfu.set.v", n, v) for n, v in enumerate(values)])
    steps += no_check([op("nfu.set.i", 8, 5), op("nfu.set.i", 9, -5), op("nfu.set.i", 10, 3),
                       op("nfu.set.tr", 11, 1), op("nfu.set.tr", 12, 65535),
                       op("nfu.set.dec", 13, 3)])
    steps.append((op("nfu.tick", 0, 14, rd=4), 0))
    steps += [(op("nfu.get.v", n, rd=1), leak(v, 1)) for n, v in enumerate(values)]
    # I leaks first, then V gains rshr(I', K_IV): ties round towards +infinity
    steps += [(op("nfu.get.i", 8, rd=1), leak(5, 1)), (op("nfu.get.v", 8, rd=1), rshr(2, 1)),
              (op("nfu.get.i", 9, rd=1), leak(-5, 1)), (op("nfu.get.v", 9, rd=1), rshr(-2, 1)),
              (op("nfu.get.v", 10, rd=1), rshr(leak(3, 1), 1)),
              (op("nfu.get.tr", 11, rd=1), 0), (op("nfu.get.tr", 12, rd=1), leak(65535, 1)),
              (op("nfu.get.dec", 13, rd=1), leak(3, 1))]
    # large shifts, and K = 0 (no memory)
    steps += no_check([cfgw("K_V", 15), cfgw("K_I", 0), op("nfu.set.v", 20, VMAX),
                       op("nfu.set.v", 21, VMIN), op("nfu.set.i", 22, 12345)])
    steps.append((op("nfu.tick", 20, 3, rd=4), 0))
    steps += [(op("nfu.get.v", 20, rd=1), leak(VMAX, 15)),
              (op("nfu.get.v", 21, rd=1), leak(VMIN, 15)), (op("nfu.get.i", 22, rd=1), 0)]
    # no stall at 2^k - 1: 7 decays to 0 in 7 ticks with K_V = 3
    steps += no_check([cfgw("K_V", 3), op("nfu.set.v", 30, 7)])
    steps += [(op("nfu.tick", 30, 1, rd=4), 0) for _ in range(6)]
    steps += [(op("nfu.get.v", 30, rd=1), 1), (op("nfu.tick", 30, 1, rd=4), 0),
              (op("nfu.get.v", 30, rd=1), 0)]
    run_steps(config, steps)


@pytest.mark.parametrize("lanes", LANES)
def test_empty_and_full_masks_and_maximum_counts(lanes):
    config = small(lanes)
    groups = -(-8 // lanes)
    steps = no_check(layer(0, 0, 32, 32, 8, 0) + [op("nfu.set.w", 0, -7),
                                                   op("nfu.set.w", 31 * 8 + 7, 1000)])
    steps += [(op("nfu.prop", 0, 0), None), (op("nfu.get.i", 32, rd=1), 0),
              (op("nfu.prop", 0, WORD), None), (op("nfu.get.i", 32, rd=1), -7),
              (op("nfu.get.i", 39, rd=1), 1000), (op("nfu.get.i", 33, rd=1), 0)]
    steps += no_check([cfgw("V_TH", 0), cfgw("K_V", 1)])
    steps += [(op("nfu.tick", 0, 32, rd=2), WORD), (op("nfu.tick", 8, 32, rd=2), WORD),
              (op("nfu.tick", 9, 32, rd=2), (1 << 31) - 1),
              (op("nfu.cfgr", imm=0, rd=1), 1),      # count overran the memory: RANGE
              (op("nfu.clear", 0, 40), None), (op("nfu.get.spk", 39, rd=1), 0),
              (op("nfu.elig", 0), None), (op("nfu.reward", 7 << 8, 5), None)]
    results = run_steps(config, steps)
    assert cycles_of("nfu.prop", steps, results) == [3, 3 + 32 * groups]
    assert cycles_of("nfu.tick", steps, results) == [6 + -(-32 // lanes)] * 2 + [
        6 + -(-31 // lanes)]
    assert cycles_of("nfu.clear", steps, results) == [2 + -(-40 // lanes)]
    assert cycles_of("nfu.elig", steps, results) == [5 + 32 * groups]
    assert cycles_of("nfu.reward", steps, results) == [5 + -(-32 // lanes)]


@pytest.mark.parametrize("lanes", LANES)
def test_back_to_back_dependent_operations(lanes):
    """Each operation issues in the cycle after the previous result and sees its writes."""
    config = small(lanes)
    steps = no_check([cfgw("V_TH", 10), cfgw("K_V", 0), op("nfu.inject", 3, 20)])
    steps += [(op("nfu.tick", 3, 1, rd=7), 1), (op("nfu.get.v", 3, rd=1), 0),
              (op("nfu.get.spk", 3, rd=1), 1), (op("nfu.get.cnt", 3, rd=1), 1),
              (op("nfu.set.cnt", 3, 65540), None), (op("nfu.get.cnt", 3, rd=1), 65535),
              (op("nfu.tick", 3, 1, rd=7), 1), (op("nfu.get.cnt", 3, rd=1), 65535),
              (cfgw("V_TH", 100), None), (op("nfu.tick", 3, 1, rd=7), 0),
              (op("nfu.get.spk", 3, rd=1), 0), (op("nfu.cfgr", imm=index_of("V_TH"), rd=2), 100),
              (op("nfu.set.i", 3, 7), None), (op("nfu.get.i", 3, rd=1), 7),
              (op("nfu.set.e", 17, -9), None), (op("nfu.get.e", 17, rd=1), -9)]
    run_steps(config, steps)


@pytest.mark.parametrize("lanes", LANES)
def test_out_of_range_operands_flag_and_clip(lanes):
    """docs/isa.md: beyond memory or layer, operations clip or do nothing and set STATUS."""
    config = small(lanes)
    status = op("nfu.cfgr", imm=0, rd=9)
    clear = cfgw("STATUS", 7)
    steps = [(op("nfu.tick", 40, 1, rd=2), 0), (status, 1), (clear, None), (status, 0),
             (op("nfu.tick", WORD, 5, rd=2), 0), (status, 1), (clear, None),
             (op("nfu.clear", 35, 10), None), (status, 1), (clear, None),
             (op("nfu.prop", 2, 1), None), (status, 4), (clear, None),
             (op("nfu.prop", WORD, 1), None), (status, 4), (clear, None),
             (op("nfu.reward", 5, 5), None), (status, 4), (clear, None)]
    steps += no_check(layer(1, 0, 40, 38, 8, 0))
    steps += [(op("nfu.elig", 1), None), (status, 1), (clear, None),
              (op("nfu.reward", 1 | 2 << 8, 5), None), (status, 1), (clear, None),
              (op("nfu.get.v", 40, rd=3), 0), (status, 1), (clear, None),
              (op("nfu.get.w", 288, rd=3), 0), (status, 1), (clear, None),
              (op("nfu.set.v", 40, 5), None), (op("nfu.set.e", WORD, 5), None),
              (op("nfu.inject", 40, 5), None), (status, 1), (clear, None),
              (op("nfu.cfgr", imm=5, rd=3), 0), (status, 2), (clear, None),
              (op("nfu.cfgr", imm=-1, rd=3), 0), (status, 2), (clear, None),
              (cfgw("NEURONS", 7), None), (op("nfu.cfgr", imm=1, rd=3), 40), (status, 2),
              (clear, None),
              (cfgw("K_V", 99), None), (op("nfu.cfgr", imm=index_of("K_V"), rd=3), 15),
              (status, 2), (clear, None),
              (cfgw("V_TH", 1 << 31), None), (op("nfu.cfgr", imm=index_of("V_TH"), rd=3), VMIN),
              (status, 2), (clear, None),
              (cfgw("L0_PRE_COUNT", 0x10000), None),
              (op("nfu.cfgr", imm=index_of("L0_PRE_COUNT"), rd=3), 0xFFFF), (status, 2),
              (clear, None), (cfgw("IN_SHIFT", 31), None), (status, 0),
              (cfgw("STATUS", 0), None), (status, 0)]
    results = run_steps(config, steps)
    assert cycles_of("nfu.clear", steps, results) == [2 + -(-5 // lanes)]  # 5 neurons left
    assert cycles_of("nfu.elig", steps, results) == [5 + 32 * -(-2 // lanes)]  # pre 32, post 2
    assert cycles_of("nfu.reward", steps, results) == [5, 5]


@pytest.mark.parametrize("lanes", LANES)
def test_a_layer_clips_against_bases_never_written_and_each_rewrite(lanes):
    """The descriptor memory keeps each field's bound beside it: a layer whose bases were
    never written clips against the reset bases (0), and each later write of one field
    moves the clipping (N 40, 36 synapse rows, 8 columns)."""
    config = small(lanes)
    status = op("nfu.cfgr", imm=0, rd=9)
    clear = cfgw("STATUS", 7)
    groups = -(-8 // lanes)
    steps = no_check([cfgw("L1_PRE_COUNT", 40), cfgw("L1_POST_COUNT", 10)])
    # pre = min(40 capped at 32, 40 - 0, 36 - 0) = 32, post = min(10 capped at 8, 40 - 0)
    steps += [(op("nfu.elig", 1), None), (status, 1), (clear, None)]
    steps += no_check([cfgw("L1_W_BASE", 30)])             # pre = 36 - 30 = 6
    steps += [(op("nfu.elig", 1), None), (status, 1), (clear, None)]
    steps += no_check([cfgw("L1_PRE_COUNT", 4), cfgw("L1_POST_COUNT", 3),
                       cfgw("L1_POST_BASE", 38)])          # pre 4, post = min(3, 40 - 38)
    steps += [(op("nfu.elig", 1), None), (status, 1), (clear, None)]
    steps += no_check([cfgw("L1_POST_BASE", 37)])          # post 3: nothing clipped
    steps += [(op("nfu.elig", 1), None), (status, 0)]
    results = run_steps(config, steps)
    assert cycles_of("nfu.elig", steps, results) == [
        5 + 32 * groups, 5 + 6 * groups, 5 + 4 * -(-2 // lanes), 5 + 4 * -(-3 // lanes)]
