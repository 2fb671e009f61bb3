"""Gateware NFU latency: every operation takes exactly the cycles of the docs/isa.md formula,
with the effective counts worked out here from the operands and the range rules."""
import pytest

from tests.support.lanes import LANES
from spikekal.hw.nfu.testbench import run_gateware
from spikekal.nfu.random_ops import RandomOps, op, suite_configs
from spikekal.nfu import latency
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE



def effective_counts(config, cfg, operation):
    """(n, pre, post, spikes) an operation processes, from docs/isa.md's range rules."""
    name, rs1, rs2 = operation.instr.name, operation.rs1, operation.rs2
    if name in ("nfu.tick", "nfu.clear"):
        limit = 32 if name == "nfu.tick" else config.neurons
        n = min(rs2, limit, config.neurons - rs1) if rs1 < config.neurons else 0
        return n, 0, 0, 0
    if name not in ("nfu.prop", "nfu.elig", "nfu.reward"):
        return 0, 0, 0, 0
    layer = rs1 & 0xFF if name == "nfu.reward" else rs1
    if layer >= config.layers:
        return 0, 0, 0, 0
    pb, pc, qb, qc, wb = cfg[LAYER_BASE + LAYER_STRIDE * layer:][:5]
    pre = max(0, min(pc, 32, config.neurons - pb, config.syn_rows - wb))
    post = max(0, min(qc, config.syn_cols, config.neurons - qb))
    if name == "nfu.reward" and rs1 >> 8 >= post:
        pre = 0
    spikes = bin(rs2 & ((1 << pre) - 1)).count("1")
    return 0, pre, post, spikes


@pytest.mark.parametrize("lanes", LANES)
def test_latency_formula_over_random_operands(lanes):
    config = suite_configs(lanes)[0]
    ops = RandomOps(config, 500 + lanes).sequence(600)
    results, _ = run_gateware(config, ops)
    # replay the operations to know the layer descriptors at each operation
    shadow = NFUModel(config)
    multi = 0
    for operation, (_, cycles) in zip(ops, results, strict=True):
        n, pre, post, spikes = effective_counts(config, shadow.state.registers, operation)
        want = latency.cycles(operation.instr.name, lanes, n=n, pre=pre, post=post,
                              spikes=spikes)
        assert cycles == want, (operation, n, pre, post, spikes)
        multi += want > 2
        shadow.execute(operation.instr, operation.word, operation.rs1, operation.rs2)
    assert multi >= 100


@pytest.mark.parametrize("lanes, ticks, props, eligs, rewards",
                         [(1, 6 + 14, 3 + 3 * 8, 5 + 6 * 8, 5 + 6),
                          (2, 6 + 7, 3 + 3 * 4, 5 + 6 * 4, 5 + 3),
                          (4, 6 + 4, 3 + 3 * 2, 5 + 6 * 2, 5 + 2),
                          (8, 6 + 2, 3 + 3 * 1, 5 + 6 * 1, 5 + 1)])
def test_hand_worked_latencies_on_the_linear_layout(lanes, ticks, props, eligs, rewards):
    """14 neurons ticked, 3 of 6 input spikes into 8 outputs, 6 x 8 eligibilities, 6 rows."""
    config = NFUConfig(neurons=16, syn_rows=8, syn_cols=8, layers=1, lanes=lanes)
    layer = [op("nfu.cfgw", rs1=v, imm=LAYER_BASE + k) for k, v in enumerate((0, 6, 6, 8, 0))]
    ops = layer + [op("nfu.tick", 0, 14, rd=5), op("nfu.prop", 0, 0b101100),
                   op("nfu.elig", 0), op("nfu.reward", 3 << 8, 100), op("nfu.get.v", 3, rd=1),
                   op("nfu.set.v", 3, 1), op("nfu.inject", 2, 9), op("nfu.cfgr", imm=16, rd=2),
                   op("nfu.clear", 0, 14)]
    results, _ = run_gateware(config, ops)
    cycles = [c for _, c in results[len(layer):]]
    assert cycles == [ticks, props, eligs, rewards, 3, 1, 1, 2, 2 + -(-14 // lanes)]
