"""The ISS's activity counters (spikekal.engines.iss.activity, spikekal.nfu.activity) against counts
worked out by hand from the programs, the core's cycle model (docs/core.md) and the NFU's
range rules and latency formulas (docs/isa.md); counting changes nothing a run does."""
from spikekal.engines.iss import Machine, run
from spikekal.engines.iss.activity import Counters
from spikekal.machine.activity import EVENTS
from spikekal.engines.iss.builder import Builder
from spikekal.nfu import latency
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import LAYER_BASE, index_of
from tests.support.random_programs import Generator
from tests.support.core_asm import image

DATA = 0x8000_1000


def counted(builder: Builder, nfu: NFUConfig | None = None, marks=None):
    counters = Counters(marks)
    machine = Machine(64 * 1024, nfu=NFUModel(nfu) if nfu else None, activity=counters)
    machine.load(builder.base, [(builder.base, builder.image())])
    return counters, run(machine)


def nonzero(events):
    return {e: n for e, n in events.items() if n}


def test_a_loop_with_memory_and_division_counts_by_hand():
    b = Builder()
    b.li("t0", 5).li("a1", DATA)                           # 4 alu
    b.label("loop").op("addi", "t0", "t0", imm=-1)         # 5 alu
    b.op("bne", rs1="t0", rs2="zero", target="loop")       # 5 branches, 4 taken
    b.op("sw", rs1="a1", rs2="t0", imm=0)                  # a RAM store
    b.op("lw", "t1", "a1", imm=0)                          # a RAM load, used next: 1 stall
    b.op("add", "t2", "t1", "t1")
    b.op("mul", "t3", "t2", "t2")
    b.op("div", "t4", "t3", "t2")                          # 33 stall cycles
    b.op("sw", rs1="zero", rs2="t0", imm=0)                # to address 0: traps, not counted
    counters, outcome = counted(b)
    events = nonzero(counters.events())
    assert outcome.reason.value == "bus-error"
    instret = 4 + 5 + 5 + 1 + 1 + 1 + 1 + 1
    assert outcome.instret == instret
    assert events == {
        "insn.alu": 4 + 5 + 1, "insn.branch": 5, "branch_taken": 4, "insn.store": 1,
        "insn.load": 1, "insn.mul": 1, "insn.div": 1, "ram_store": 1, "ram_load": 1,
        "rf_write": 4 + 5 + 1 + 1 + 1 + 1,                 # li x2, addi x5, lw, add, mul, div
        "cycles": instret + 4 + 1 + 1 + 33,                # redirects, load-use, mul, divide
        "fetch": instret + 4,                              # each redirect refetches one word
        "rf_read": 2 * (instret + 4)}                      # (execute holds through mul, div)
    assert events["cycles"] == outcome.cycles


def test_nfu_operations_count_their_neurons_synapses_and_latency():
    c = NFUConfig()
    b = Builder()
    b.li("t0", 100).op("nfu.cfgw", rs1="t0", imm=index_of("V_TH"))
    for k, value in enumerate((0, 3, 3, 2, 0)):            # layer 0: pre 0..2, post 3..4
        b.li("t0", value).op("nfu.cfgw", rs1="t0", imm=LAYER_BASE + k)
    b.li("a0", 62).li("t0", 500).op("nfu.set.bias", rs1="a0", rs2="t0")   # 62 fires
    b.li("t1", 4).op("nfu.tick", "a2", "a0", "t1")         # 62..65 clipped to 62, 63
    b.li("t2", 0b1101).op("nfu.prop", rs1="zero", rs2="t2")    # spikes 0 and 2 of pre 3
    b.op("nfu.elig", rs1="zero")
    b.li("t3", 1 << 8).op("nfu.reward", rs1="t3", rs2="t0")    # column 1: 3 rows
    b.li("t3", 5 << 8).op("nfu.reward", rs1="t3", rs2="t0")    # column 5 of 2: none
    b.op("nfu.set.tr", rs1="zero", rs2="t0").op("nfu.set.e", rs1="zero", rs2="t0")
    b.op("nfu.get.w", "a3", "zero").op("nfu.inject", rs1="a0", rs2="t0")
    counters, outcome = counted(b.exit(), c)
    events = counters.events()
    ops = {"cfgw": 6, "set_n": 2, "tick": 1, "prop": 1, "elig": 1, "reward": 2, "set_s": 1,
           "get_s": 1, "inject": 1}
    assert {e: n for e, n in events.items() if e.startswith("nfu.") and n} == {
        f"nfu.{op}": n for op, n in ops.items()}
    busy = (6 + 2 + 1 + 1) * 1 + latency.tick(1, 2) + latency.prop(1, 2, 2) \
        + latency.elig(1, 3, 2) + latency.reward(1, 3) + latency.reward(1, 0) \
        + latency.SINGLE["get_s"]
    assert events["nfu_busy"] == busy
    # reads only where used, one a step: tick 2 steps, prop 2 spikes x 2 posts, elig 3 x 2,
    # the first reward 3 rows, the second none; the get one synapse row in SETUP
    assert events["neuron_read"] == 2 + 4 + 6                # tick, prop, elig
    assert events["pre_read"] == 6                           # elig
    assert events["synapse_read"] == 4 + 6 + 3 + 1           # prop, elig, reward, get.w
    assert (events["neuron_update"], events["spike"], events["sop"]) == (2, 1, 2 * 2)
    assert (events["elig_update"], events["weight_update"]) == (3 * 2, 3)
    assert events["neuron_write"] == 1 + 2 + 2 + 1 + 1       # set.bias, tick, prop, set.tr, inject
    assert events["pre_write"] == 2 + 1                      # the tick, set.tr
    assert events["synapse_write"] == 6 + 3 + 1              # elig, reward, set.e
    assert events["cycles"] == outcome.cycles


def test_snapshots_count_the_stretch_between_two_visits():
    b = Builder()
    b.li("t0", 5)
    b.label("loop").op("addi", "t0", "t0", imm=-1)
    b.op("bne", rs1="t0", rs2="zero", target="loop")
    loop = b.labels["loop"]
    counters, _ = counted(b.exit(), marks={loop: {1, 3}})
    taken = counters.snapshots[loop]
    events = nonzero(counters.events(taken[1], taken[3]))
    assert events == {"insn.alu": 2, "insn.branch": 2, "branch_taken": 2, "rf_write": 2,
                      "cycles": 6, "fetch": 6, "rf_read": 12}


def test_counting_changes_no_result():
    for seed in range(3):
        entry, segments = image(Generator(seed, nfu=True).source(120))
        runs = []
        for counters in (None, Counters()):
            machine = Machine(16 * 1024, nfu=NFUModel(NFUConfig()), activity=counters)
            machine.load(entry, segments)
            rows: list[tuple] = []
            outcome = run(machine, trace=rows)
            runs.append((outcome, rows, list(machine.host_trace)))
            if counters is not None:
                assert counters.events()["cycles"] == outcome.cycles, f"seed {seed}"
        assert runs[0] == runs[1], f"seed {seed}"


def test_every_event_is_named_once():
    assert len(EVENTS) == len(set(EVENTS))
