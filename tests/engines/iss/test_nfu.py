"""NFU instructions on the ISS: operands reach the golden model, results reach rd, state
matches a golden NFU driven directly, and cycles follow the latency formulas."""
from dataclasses import replace

from spikekal.engines.iss import TimingModel
from spikekal.engines.iss.builder import Builder, execute
from spikekal.machine.memory_map import RAM_BASE
from spikekal.nfu import latency
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import index_of

NO_PENALTIES = TimingModel(branch_taken=0, jal=0, jalr=0, load_use=0, mul=0, div=0, nfu_issue=0)


def network_program() -> Builder:
    """Configure a 4 -> 4 layer, drive neuron 1 over threshold, tick, propagate, read back."""
    b = Builder()
    for name, value in (("V_TH", 100), ("L0_PRE_BASE", 0), ("L0_PRE_COUNT", 4),
                        ("L0_POST_BASE", 4), ("L0_POST_COUNT", 4), ("L0_W_BASE", 0)):
        b.li("t1", value).op("nfu.cfgw", rs1="t1", imm=index_of(name))
    cols = NFUConfig().syn_cols
    b.li("t1", 1 * cols + 2).li("t2", -50).op("nfu.set.w", rs1="t1", rs2="t2")  # w[1][2] = -50
    b.li("t1", 1).li("t2", 5000).op("nfu.inject", rs1="t1", rs2="t2")
    b.li("s1", 8).op("nfu.tick", "s2", "zero", "s1")          # s2 = spike mask
    b.op("nfu.prop", rs1="zero", rs2="s2")
    b.li("t1", 6).op("nfu.get.i", "s3", "t1")                  # s3 = current of neuron 6
    b.li("t1", 1).op("nfu.get.cnt", "s4", "t1")                # s4 = spike count of neuron 1
    b.op("nfu.get.v", "zero", "t1")                            # a result to x0 is dropped
    return b.exit("zero")


def reference_nfu(config=None) -> NFUModel:
    """The same operations called on the golden model directly."""
    ref = NFUModel(config)
    ref.configure(V_TH=100)
    ref.set_layer(0, 0, 4, 4, 4, 0)
    ref.set_synapse(0, 1 * ref.config.syn_cols + 2, (-50) & 0xFFFF_FFFF)
    ref.inject(1, 5000)
    mask, _ = ref.tick(0, 8)
    ref.prop(0, mask)
    return ref


def test_nfu_program_matches_the_golden_model():
    ref = reference_nfu()
    m, outcome = execute(network_program(), nfu=NFUModel())
    assert outcome.reason == "exit", outcome
    assert m.nfu.state == ref.state
    expected_mask = int(ref.get_neuron(5, 1)[0]) << 1          # spk flag of neuron 1
    assert expected_mask == 0b10 and m.regs[18] == expected_mask
    assert m.regs[19] == ref.get_neuron(1, 6)[0] == (-50) & 0xFFFF_FFFF
    assert m.regs[20] == 1
    assert m.regs[0] == 0


def _nfu_extra_cycles(lanes: int) -> int:
    """Stall cycles of network_program's NFU operations from the latency formulas."""
    single = latency.SINGLE
    ops = [single["cfgw"]] * 6 + [single["set_n"], single["inject"], latency.tick(lanes, 8),
                                  latency.prop(lanes, 4, 1), single["get_n"], single["get_n"],
                                  single["get_n"]]
    return sum(op - 1 for op in ops)


def test_nfu_latency_enters_the_cycle_count_and_only_it_depends_on_lanes():
    runs = {}
    for lanes in (1, 2, 4, 8):
        nfu = NFUModel(replace(NFUConfig(), lanes=lanes))
        m, outcome = execute(network_program(), nfu=nfu, timing=NO_PENALTIES)
        runs[lanes] = (m.regs[:32], outcome.instret)
        assert outcome.cycles == outcome.instret + _nfu_extra_cycles(lanes)
    assert len(set(map(repr, runs.values()))) == 1   # same registers for every LANES


def test_nfu_issue_overhead_is_per_nfu_instruction():
    _, base = execute(network_program(), nfu=NFUModel(), timing=NO_PENALTIES)
    _, more = execute(network_program(), nfu=NFUModel(), timing=replace(NO_PENALTIES, nfu_issue=3))
    assert more.cycles - base.cycles == 3 * 13


def test_nfu_instruction_without_an_nfu_is_illegal():
    _m, outcome = execute(Builder().op("nfu.tick", "s2", "zero", "s1").exit("zero"))
    assert (outcome.reason, outcome.pc, outcome.instret) == ("illegal", RAM_BASE, 0)
    assert "no NFU" in outcome.detail
