"""The software NFU (spikekal.nfu.software) against the real NFU on the ISS and the golden
model.

Programs here run a table of NFU operations through one stub per (instruction, immediate,
register choice): the stub loads the operands from the table, executes the instruction
(the real Xnfu one, or ``call(...)`` into the library) and writes rd to the host trace
port. The same table runs (a) with real instructions on an ISS with a golden NFU and (b)
with the library on an ISS without one; every rd and the complete final state must equal
each other and the golden model run directly in Python.
"""
import dataclasses
import random
import subprocess
from functools import lru_cache

import numpy as np
import pytest
from tests.support.tools import require_tool

from spikekal.toolchain.asm import assemble
from spikekal.toolchain.asm.output import raw_binary
from spikekal.analysis.software_nfu import cycle_table, format_cycle_table
from spikekal.nfu.software.library import Library
from spikekal.nfu.software import CLOBBERED, ROWS, call, key_of, library, read_state
from spikekal.toolchain.elf import read_elf
from spikekal.nfu.random_ops import RandomOps, op, suite_configs
from spikekal.isa.table import NEURON_FIELDS, NFU as NFU_ROWS, SYNAPSE_FIELDS
from spikekal.engines.iss import Machine, run
from spikekal.machine.memory_map import HOST_BASE, RAM_BASE
from spikekal.nfu.config import BIAS, CNT, DEC, SPK, TR, E, I, NFUConfig, V, W
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import (LAYER_BASE, LAYER_STRIDE, STATUS_CFG, STATUS_LAYER,
                                    STATUS_RANGE, index_of)
from tests.support.paths import DOCS, FIRMWARE

RAM = 1 << 20
OPERANDS = ("a0", "a1", "a2", "a5", "t0", "t3", "t6", "s2", "s3")   # a0/a1 swaps included
RESULTS = ("a0", "a1", "t1", "t4", "s2", "s3", "zero")
CANARIES = ("s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", "gp", "tp")
CANARY = [0x5A5A0000 + 17 * k for k in range(len(CANARIES))]

# configurations: the suites' two (default widths; narrow widths that saturate), the
# machine's default, one whose intermediates need 64-bit pairs, one past imm12 offsets
WIDE = NFUConfig(neurons=24, syn_rows=12, syn_cols=8, layers=2, v_bits=32, i_bits=32,
                 bias_bits=32, trace_bits=32, dec_bits=32, cnt_bits=32, w_bits=32, e_bits=32,
                 reward_bits=32, amp_bits=16)
FAR = NFUConfig(neurons=200, syn_rows=40, syn_cols=32, layers=5, v_bits=31, i_bits=30,
                bias_bits=31, trace_bits=31, w_bits=27, e_bits=20, reward_bits=12, amp_bits=2)


class Table:
    """Stubs and their operand table for a list of ``Operation``s (seeded register choice)."""

    def __init__(self, ops, seed: int, variants: int = 2, results=RESULTS):
        rng = random.Random(seed)
        self.ops = ops
        self.stubs: list[tuple] = []        # (row, imm, rs1, rs2, rd)
        index: dict[tuple, list[int]] = {}
        self.rows = []
        for o in ops:
            key = (o.instr.name, o.imm if o.instr.fmt == "I" else 0)
            if key not in index:
                index[key] = []
                for _ in range(variants):
                    rs1, rs2 = rng.sample(OPERANDS, 2)
                    rd = rng.choice(results) if "rd" in o.instr.operands else None
                    index[key].append(len(self.stubs))
                    self.stubs.append((o.instr, key[1], rs1, rs2, rd))
            self.rows.append(rng.choice(index[key]))

    def words(self) -> bytes:
        out = bytearray()
        for stub, o in zip(self.rows, self.ops, strict=True):
            out += b"".join((x & 0xFFFF_FFFF).to_bytes(4, "little") for x in (stub, o.rs1, o.rs2))
        return bytes(out + (0xFFFF_FFFF).to_bytes(4, "little") * 3)

    def source(self, soft: bool) -> str:
        lines = ["    .text", "    .globl _start", "_start:", "    la sp, __stack_top",
                 f"    li s0, {HOST_BASE}", "    la s1, ops"]
        lines += [f"    li {r}, {v}" for r, v in zip(CANARIES, CANARY, strict=True)]
        lines += [".Lloop:", "    lw t0, 0(s1)", "    bltz t0, .Lend", "    slli t0, t0, 2",
                  "    la t1, .Lstubs", "    add t1, t1, t0", "    lw t1, 0(t1)", "    jr t1"]
        for k, (row, imm, rs1, rs2, rd) in enumerate(self.stubs):
            lines.append(f".Lstub{k}:")
            uses = row.operands
            if "rs1" in uses:
                lines.append(f"    lw {rs1}, 4(s1)")
            if "rs2" in uses:
                lines.append(f"    lw {rs2}, 8(s1)")
            if soft:
                lines += ["    " + x for x in call(key_of(row), rd, rs1, rs2,
                                                    imm if "imm" in uses else None)]
            else:
                names = {"rd": rd, "rs1": rs1, "rs2": rs2, "imm": str(imm)}
                lines.append(f"    {row.name} " + ", ".join(names[o] for o in uses))
            if rd is not None and rd != "zero":
                lines.append(f"    sw {rd}, 8(s0)")
            lines += ["    addi s1, s1, 12", "    j .Lloop"]
        lines += [".Lend:"] + [f"    sw {r}, 8(s0)" for r in CANARIES + ("sp",)]
        lines += ["    li a0, 0", "    li a7, 93", "    ecall", "    .data", "    .balign 4",
                  ".Lstubs:"] + [f"    .word .Lstub{k}" for k in range(len(self.stubs))]
        lines += ["    .bss", "    .balign 4", "ops:", f"    .zero {12 * (len(self.ops) + 1)}"]
        return "\n".join(lines) + "\n"

    def expected_trace(self, results) -> list[int]:
        """The host trace: rd of every operation whose stub writes a register, then the
        canaries and sp (from ``results``: the golden rd values)."""
        out = [value for stub, value in zip(self.rows, results, strict=True)
               if self.stubs[stub][4] not in (None, "zero")]
        return out + CANARY + [RAM_BASE + RAM]


@lru_cache(maxsize=16)
def library_text(config: NFUConfig) -> str:
    return library(config)


def run_table(config: NFUConfig, table: Table, soft: bool):
    """Run the table's program: (outcome, machine, program)."""
    sources = [("ops.s", table.source(soft))]
    if soft:
        sources.append(("nfu_soft.s", library_text(config)))
    program = assemble(sources, ram_size=RAM)
    m = Machine(RAM, nfu=None if soft else NFUModel(config))
    m.load(program.entry, [program.image()])
    address = {s.name: s.value for s in program.symbols}["ops"]
    data = table.words()
    m.ram[address - RAM_BASE:address - RAM_BASE + len(data)] = data
    outcome = run(m, max_insns=50_000_000)
    return outcome, m, program


def soft_state(config: NFUConfig, m: Machine, program):
    address = {s.name: s.value for s in program.symbols}
    return read_state(config, address.__getitem__,
                      lambda a, n: list(m.u32[(a - RAM_BASE) >> 2:((a - RAM_BASE) >> 2) + n]))


def golden_run(config: NFUConfig, ops):
    """(rd values, final state) of the golden model executing ``ops`` directly."""
    golden = NFUModel(config)
    results = [golden.execute(o.instr, o.word, o.rs1, o.rs2)[0] for o in ops]
    return results, golden.state


def state_difference(a, b) -> str | None:
    """'field[index]: a=.. b=..' of the first element where two NFUStates differ."""
    for index, (x, y) in enumerate(zip(a.registers, b.registers, strict=False)):
        if x != y:
            return f"cfg[{index}]: {x} != {y}"
    if len(a.registers) != len(b.registers):
        return f"registers length {len(a.registers)} != {len(b.registers)}"
    for names, xs, ys in ((NEURON_FIELDS, a.neurons, b.neurons),
                          (SYNAPSE_FIELDS, a.synapses, b.synapses)):
        diff = np.argwhere(xs != ys)
        if len(diff):
            where = tuple(int(v) for v in diff[0])
            return f"{names[where[0]]}{list(where[1:])}: {int(xs[where])} != {int(ys[where])}"
    return None


def first_divergence(config: NFUConfig, ops, seed: int) -> str:
    """Bisect for the first operation after which the soft NFU differs from the golden model."""
    def differs(k):
        table = Table(ops[:k], seed)
        outcome, m, program = run_table(config, table, soft=True)
        results, state = golden_run(config, ops[:k])
        return (outcome.reason != "exit" or m.host_trace != table.expected_trace(results)
                or soft_state(config, m, program) != state)

    lo, hi = 0, len(ops)          # the prefix of lo operations agrees, of hi does not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if differs(mid) else (mid, hi)
    k = hi - 1
    table = Table(ops[:hi], seed)
    outcome, m, program = run_table(config, table, soft=True)
    results, state = golden_run(config, ops[:hi])
    got = m.host_trace[:-len(CANARY) - 1] if outcome.reason == "exit" else m.host_trace
    return (f"seed {seed}: first divergence at op {k} ({ops[k]}): outcome {outcome.reason}, "
            f"rd golden={results[k]}, soft trace tail={got[-1:]}, state (soft vs golden): "
            f"{state_difference(soft_state(config, m, program), state)}")


def check_sequence(config: NFUConfig, ops, seed: int) -> None:
    """(a) real Xnfu on the ISS, (b) the library on the ISS, (c) the golden model: equal."""
    table = Table(ops, seed)
    results, golden = golden_run(config, ops)
    want = table.expected_trace(results)
    outcome, m, _ = run_table(config, table, soft=False)
    assert outcome.reason == "exit", f"seed {seed}: real NFU program: {outcome.message()}"
    assert m.host_trace == want, f"seed {seed}: real NFU rd values differ from the golden model"
    assert m.nfu.state == golden, f"seed {seed}: {state_difference(m.nfu.state, golden)}"
    outcome, m, program = run_table(config, table, soft=True)
    soft = soft_state(config, m, program)
    if outcome.reason != "exit" or m.host_trace != want or soft != golden:
        pytest.fail(first_divergence(config, ops, seed))


# ---- differential -------------------------------------------------------------------------
DEFAULT_CONFIGS = {"suite-default-widths": suite_configs(1)[0],
                   "suite-narrow-widths": suite_configs(1)[1], "wide": WIDE}


DEFAULT_OPS = 300        # per configuration
SLOW_OPS = 20_000        # per configuration (7 configurations), in runs of 5000 from reset
SLOW_CONFIGS = {**{f"{name}-lanes{lanes}": dataclasses.replace(config, lanes=lanes)
                   for name, config in list(DEFAULT_CONFIGS.items())[:2] for lanes in (1, 8)},
                "wide": WIDE, "far": FAR, "machine-default": NFUConfig()}


@pytest.mark.parametrize("name", DEFAULT_CONFIGS)
def test_random_sequences_match_the_real_nfu_and_the_golden_model(name):
    config = DEFAULT_CONFIGS[name]
    seed = 700 + list(DEFAULT_CONFIGS).index(name)
    check_sequence(config, RandomOps(config, seed).sequence(DEFAULT_OPS), seed)


def test_results_do_not_depend_on_lanes():
    """The library is the same text for every LANES; the real NFU at LANES 8 agrees with it."""
    config = DEFAULT_CONFIGS["suite-default-widths"]
    texts = {library(dataclasses.replace(config, lanes=lanes)) for lanes in (1, 2, 4, 8)}
    assert len(texts) == 1
    check_sequence(dataclasses.replace(config, lanes=8),
                   RandomOps(config, 710).sequence(DEFAULT_OPS), 710)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW_CONFIGS)
def test_long_random_sequences_match(name):
    config = SLOW_CONFIGS[name]
    for chunk in range(SLOW_OPS // 5000):
        seed = 20_000 + 100 * list(SLOW_CONFIGS).index(name) + chunk
        check_sequence(config, RandomOps(config, seed).sequence(5000), seed)


def test_the_configurations_take_both_code_paths():
    """The suites run 32-bit and 64-bit-pair forms of every compute operation, and far fields."""
    def forms(config):
        text = library(config)
        return {op: "64-bit pairs" in text.split(f"nfu_soft_{op}:")[0].rsplit("# nfu.", 1)[1]
                for op in ("tick", "prop", "elig", "reward")}
    assert set(forms(NFUConfig()).values()) == {False}
    assert set(forms(WIDE).values()) == {True}
    assert Library(NFUConfig()).fields_reachable
    assert not Library(FAR).fields_reachable


# ---- hand-worked vectors --------------------------------------------------------------------
def execute(model: str, ops, config: NFUConfig = NFUConfig()):
    """(rd values of the operations that have one, final state) from the soft library on the
    ISS ("soft") or from the golden model ("golden")."""
    if model == "golden":
        results, state = golden_run(config, ops)
        return [v for o, v in zip(ops, results, strict=True) if "rd" in o.instr.operands], state
    table = Table(ops, seed=0, variants=1, results=RESULTS[:-1])
    outcome, m, program = run_table(config, table, soft=True)
    assert outcome.reason == "exit", outcome.message()
    assert m.host_trace[-len(CANARY) - 1:] == CANARY + [RAM_BASE + RAM], "callee-saved changed"
    return m.host_trace[:-len(CANARY) - 1], soft_state(config, m, program)


def cfgw(name, value):
    return op("nfu.cfgw", rs1=value, imm=name if isinstance(name, int) else index_of(name))


def cfgr(name):
    return op("nfu.cfgr", imm=name if isinstance(name, int) else index_of(name), rd=1)


def put(field, index, value):
    return op(f"nfu.set.{field}", rs1=index, rs2=value)


def get(field, index):
    return op(f"nfu.get.{field}", rs1=index, rd=1)


def neuron(n, **fields):
    return [put(f, n, v) for f, v in fields.items()]


def syn(row, col):
    return row * NFUConfig().syn_cols + col


HAND_VECTORS: list = []  # the functions building each hand-worked vector's operations


def hand_vector(build):
    HAND_VECTORS.append(build)
    return build


STATUS = cfgr("STATUS")
CLEAR_STATUS = cfgw("STATUS", 7)
MODELS = ["soft", "golden"]
LIF = [cfgw(n, v) for n, v in (("K_I", 1), ("K_V", 2), ("K_IV", 1), ("V_TH", 100),
                                ("V_RESET", -10), ("V_REST", 5), ("K_TR", 1), ("K_DEC", 2),
                                ("A_TR", 50), ("A_DEC", 40))]


def fields_of(state, n):
    return tuple(int(state.neurons[f, n]) for f in (V, I, TR, DEC, BIAS, SPK, CNT))


@hand_vector
def tick_reset_to_v_reset_ops():
    ops = LIF + neuron(0, v=50, i=41, bias=20, tr=10, dec=9, cnt=3) + neuron(
        1, v=120, i=30, bias=11, tr=10, dec=9, cnt=3) + neuron(2, v=-37, i=-41, bias=-3) + [
        put("v", 3, 77), op("nfu.tick", 0, 3, rd=1), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_tick_reset_to_v_reset_by_hand(model):
    rd, st = execute(model, tick_reset_to_v_reset_ops())
    assert rd == [0b010, 0]
    # I' = leak(41, 1) = 20; V' = 5 + leak(45, 2) + rshr(40, 1) = 5 + 33 + 20 = 58: no spike;
    # tr = leak(10, 1) = 5, dec = leak(9, 2) = 6
    assert fields_of(st, 0) == (58, 20, 5, 6, 20, 0, 3)
    # I' = 15; V' = 5 + leak(115, 2) + rshr(26, 1) = 5 + 86 + 13 = 104 >= 100: V = V_RESET;
    # tr = 5 + 50, dec = 6 + 40, cnt + 1
    assert fields_of(st, 1) == (-10, 15, 55, 46, 11, 1, 4)
    # towards zero from below: I' = leak(-41, 1) = -20; V' = 5 + leak(-42, 2) + rshr(-23, 1)
    # = 5 - 31 - 11 = -37 (rshr's tie -11.5 goes up)
    assert fields_of(st, 2) == (-37, -20, 0, 0, -3, 0, 0)
    assert fields_of(st, 3)[0] == 77                    # outside the range: untouched


@hand_vector
def tick_reset_by_subtraction_ops():
    ops = LIF + [cfgw("RESET_MODE", 1)] + neuron(0, v=120, i=30, bias=11) + neuron(
        1, v=132) + neuron(2, v=0) + [op("nfu.tick", 0, 3, rd=1)]
    ops += [cfgw("V_RESET", 8388000)] + neuron(10, v=8000000, bias=8388607) + neuron(
        11, v=-8388608, bias=-8388608) + [op("nfu.tick", 10, 2, rd=1), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_tick_reset_by_subtraction_by_hand(model):
    rd, st = execute(model, tick_reset_by_subtraction_ops())
    assert rd == [0b011, 0b01, 0]
    assert fields_of(st, 0)[0] == 104 - 110             # V' - (V_TH - V_RESET)
    assert fields_of(st, 1)[0] == -10                   # V' = 5 + leak(127, 2) = 100 = V_TH
    assert fields_of(st, 2)[0] == 2                     # 5 + leak(-5, 2) = 5 - 3: no spike
    # V' = 5 + 5999996 + 4194304 saturates to V_MAX and spikes; V_RESET > V_TH makes the
    # subtraction add: V_RESET + (V' - V_TH) saturates again
    assert fields_of(st, 10)[:2] + fields_of(st, 10)[5:6] == (8388607, 0, 1)
    # V' = 5 - 6291459 - 4194304 saturates to V_MIN
    assert fields_of(st, 11)[0] == -8388608 and fields_of(st, 11)[5] == 0


@hand_vector
def tick_traces_and_count_saturate_ops():
    ops = [cfgw(n, v) for n, v in (("K_TR", 15), ("A_TR", 50), ("K_DEC", 0),
                                    ("A_DEC", 65535), ("V_TH", -8388608))]
    ops += neuron(20, tr=65535, dec=1234, cnt=65535) + neuron(21, tr=100, cnt=65534)
    ops += [op("nfu.tick", 20, 2, rd=1)]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_tick_traces_and_count_saturate_by_hand(model):
    rd, st = execute(model, tick_traces_and_count_saturate_ops())
    assert rd == [0b11]                                 # V' >= V_MIN = V_TH: both fire
    # tr: leak(65535, 15) = 65533, + 50 saturates; dec: leak(x, 0) = 0, + 65535; cnt stays
    assert fields_of(st, 20)[2:] == (65535, 65535, 0, 1, 65535)
    assert fields_of(st, 21)[2:] == (99 + 50, 65535, 0, 1, 65535)


@hand_vector
def tick_ranges_ops():
    ops = [cfgw("V_TH", -8388608), op("nfu.tick", 60, 10, rd=1), STATUS, CLEAR_STATUS,
           op("nfu.tick", 0, 40, rd=1), STATUS, CLEAR_STATUS, op("nfu.tick", 64, 1, rd=1),
           STATUS, CLEAR_STATUS, op("nfu.tick", 0xFFFFFFFF, 0, rd=1), STATUS,
           op("nfu.tick", 5, 0, rd=1), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_tick_ranges_by_hand(model):
    rd, st = execute(model, tick_ranges_ops())
    assert rd == [0b1111, STATUS_RANGE, 0xFFFFFFFF, STATUS_RANGE, 0, STATUS_RANGE, 0, 0, 0, 0]
    assert int(st.neurons[CNT, 31]) == 1 and int(st.neurons[CNT, 32]) == 0


def layer(index, *values):
    """cfgw of layer ``index``'s descriptor: PRE_BASE, PRE_COUNT, POST_BASE, POST_COUNT, W_BASE."""
    return [cfgw(LAYER_BASE + LAYER_STRIDE * index + k, v) for k, v in enumerate(values)]


PROP_LAYER = layer(0, 10, 3, 20, 4, 2)


@hand_vector
def prop_ops():
    weights = {(2, 0): 7, (4, 0): -20, (2, 1): 1000, (4, 1): -900, (2, 2): 30000,
               (3, 2): 5000, (2, 3): -32768, (4, 3): -32768, (2, 4): 99, (5, 0): 1000}
    ops = PROP_LAYER + [put("w", syn(r, c), v) for (r, c), v in weights.items()]
    ops += [put("i", 20 + j, v) for j, v in enumerate((100, 8388000, 8388000, -8388000, 5))]
    ops += [op("nfu.prop", 0, 0b1101), STATUS, op("nfu.prop", 0, 0), op("nfu.prop", 4, 1),
            STATUS, CLEAR_STATUS, cfgw("L0_PRE_COUNT", 40), op("nfu.prop", 0, 0), STATUS,
            CLEAR_STATUS, cfgw("L0_PRE_COUNT", 3), cfgw("L0_POST_BASE", 70),
            op("nfu.prop", 0, 0b1101), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_prop_by_hand(model):
    rd, st = execute(model, prop_ops())
    # mask bits 0 and 2 are pre rows 2 and 4; bit 3 is beyond pre = 3 (row 5 ignored)
    assert [int(x) for x in st.neurons[I, 20:25]] == [
        100 + 7 - 20,
        8388000 + 1000 - 900,             # exact, saturated once (per step: 8387707)
        8388607,                          # 8388000 + 30000 (row 3 not in the mask)
        -8388608,                         # -8388000 - 65536
        5]                                # column 4 is beyond post = 4
    # a layer that does not exist: LAYER; pre clipped to 32: RANGE; post past memory: RANGE
    assert rd == [0, STATUS_LAYER, STATUS_RANGE, STATUS_RANGE]


ELIG_LAYER = layer(1, 30, 2, 40, 3, 10)


@hand_vector
def elig_ops():
    ops = ELIG_LAYER + [cfgw(n, v) for n, v in (("K_E", 2), ("A_PLUS", 3), ("A_MINUS", 2),
                                                 ("E_SHIFT", 2))]
    ops += neuron(30, spk=1, tr=10) + neuron(31, spk=0, tr=7)
    ops += neuron(40, spk=1, tr=5) + neuron(41, spk=0, tr=9) + neuron(42, spk=1, tr=1)
    e = {(10, 0): 8, (10, 1): -9, (10, 2): 0, (10, 3): 44, (11, 0): 100, (11, 2): -32768}
    ops += [put("e", syn(r, c), v) for (r, c), v in e.items()] + [op("nfu.elig", 1)]
    # saturation: a 2 -> 1 layer with the largest terms
    ops += layer(2, 50, 2, 52, 1, 20)
    ops += [cfgw(n, v) for n, v in (("K_E", 1), ("A_PLUS", 255), ("A_MINUS", 255),
                                    ("E_SHIFT", 0))]
    ops += neuron(50, spk=0, tr=65535) + neuron(51, spk=1, tr=0) + neuron(52, spk=1, tr=65535)
    ops += [put("e", syn(20, 0), 1000), put("e", syn(21, 0), -1000), op("nfu.elig", 2)]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_elig_by_hand(model):
    _, st = execute(model, elig_ops())
    # pot = rshr(3 * tr_pre, 2): 8, 5; dep = rshr(2 * tr_post, 2): 3, 5, 1
    # row 0 (pre spiked): leak(8) + 8 - 3, leak(-9) - 5, 0 + 8 - 1
    # row 1: leak(100) + 5, leak(0), leak(-32768) + 5
    assert [int(x) for x in st.synapses[E, 10, :4]] == [6 + 8 - 3, -6 - 5, 7, 44]
    assert [int(x) for x in st.synapses[E, 11, :3]] == [75 + 5, 0, -24576 + 5]
    # 500 + 255 * 65535 and -500 - 255 * 65535 saturate
    assert [int(st.synapses[E, 20, 0]), int(st.synapses[E, 21, 0])] == [32767, -32768]


@hand_vector
def reward_ops():
    ops = ELIG_LAYER + [cfgw(n, v) for n, v in (("LR_SHIFT", 3), ("W_MIN", -100),
                                                 ("W_MAX", 5000))]
    cells = {(10, 0): (9, 0), (10, 1): (50, -11), (11, 1): (4990, 3), (10, 2): (0, 2),
             (11, 2): (0, -1)}
    for (r, c), (w, e) in cells.items():
        ops += [put("w", syn(r, c), w), put("e", syn(r, c), e)]
    ops += [op("nfu.reward", 1 | 1 << 8, 1000), cfgw("W_MAX", 32767),
            op("nfu.reward", 1 | 2 << 8, 100000), STATUS,
            op("nfu.reward", 1 | 3 << 8, 5), STATUS, CLEAR_STATUS,
            op("nfu.reward", 9 | 1 << 8, 5), STATUS, CLEAR_STATUS,
            cfgw("W_MIN", 300), cfgw("W_MAX", 200), op("nfu.reward", 1, 0), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_reward_by_hand(model):
    rd, st = execute(model, reward_ops())
    w = st.synapses[W]
    # column 1, R = 1000: 50 + rshr(-11000, 3) = 50 - 1375 -> W_MIN; 4990 + 375 -> W_MAX
    assert (int(w[10, 1]), int(w[11, 1])) == (-100, 5000)
    # column 2, R = 100000 -> 32767: rshr(65534, 3) = 8192; rshr(-32767, 3) = -4096 -> W_MIN
    assert (int(w[10, 2]), int(w[11, 2])) == (8192, -100)
    # j = 3 is beyond post: RANGE; layer 9 does not exist: LAYER only;
    # W_MIN > W_MAX: column 0 ends at W_MAX
    assert rd == [0, STATUS_RANGE, STATUS_LAYER, 0]
    assert (int(w[10, 0]), int(w[11, 0])) == (200, 200)
    assert int(st.synapses[E, 10, 1]) == -11            # eligibilities are not changed


@hand_vector
def inject_ops():
    ops = [cfgw("IN_SHIFT", 4), op("nfu.inject", 0, 1000), op("nfu.inject", 1, -1000),
           op("nfu.inject", 2, 24), op("nfu.inject", 3, -24), cfgw("IN_SHIFT", 0),
           op("nfu.inject", 4, 0x7FFFFFFF), op("nfu.inject", 5, 0x80000000),
           cfgw("IN_SHIFT", 31), op("nfu.inject", 6, 0x7FFFFFFF),
           op("nfu.inject", 7, 0x80000000), STATUS, op("nfu.inject", 64, 5), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_inject_by_hand(model):
    rd, st = execute(model, inject_ops())
    # rshr(1000, 4) = 63, rshr(-1000, 4) = -62, ties up: 1.5 -> 2, -1.5 -> -1; saturation;
    # IN_SHIFT 31 without overflow: rshr(2^31 - 1, 31) = 1, rshr(-2^31, 31) = -1
    assert [int(x) for x in st.neurons[BIAS, :8]] == [63, -62, 2, -1, 8388607, -8388608, 1, -1]
    assert rd == [0, STATUS_RANGE]


@hand_vector
def clear_ops():
    ops = [cfgw("V_REST", 5)]
    for n in range(5, 9):
        ops += neuron(n, v=-70, i=3, tr=4, dec=5, bias=9, spk=1, cnt=6)
    ops += [op("nfu.clear", 5, 3), STATUS, op("nfu.clear", 62, 5), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_clear_by_hand(model):
    rd, st = execute(model, clear_ops())
    for n in (5, 6, 7):
        assert fields_of(st, n) == (5, 0, 0, 0, 9, 0, 0)      # bias kept
    assert fields_of(st, 8) == (-70, 3, 4, 5, 9, 1, 6)
    assert rd == [0, STATUS_RANGE]                              # 62, 63 of 62 .. 66


@hand_vector
def field_access_ops():
    ops = [put("v", 0, 0x7FFFFFFF), put("v", 1, -9000000), put("tr", 2, 0xFFFFFFFF),
           put("tr", 3, 7), put("spk", 4, 2), put("w", 9, -50), put("e", 10, 40000),
           get("v", 0), get("v", 1), get("tr", 2), get("tr", 3), get("spk", 4), get("w", 9),
           get("e", 10), get("cnt", 3), STATUS, get("v", 64), STATUS, CLEAR_STATUS,
           put("w", 512, 1), STATUS, CLEAR_STATUS, get("e", 0xFFFFFFFF), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_field_access_by_hand(model):
    rd, st = execute(model, field_access_ops())
    assert rd == [8388607, 0xFF800000, 65535, 7, 1, 0xFFFFFFCE, 32767, 0, 0,
                  0, STATUS_RANGE, STATUS_RANGE, 0, STATUS_RANGE]
    assert int(st.synapses[W, 1, 1]) == -50 and int(abs(st.synapses[W]).sum()) == 50


@hand_vector
def configuration_ops():
    ops = [cfgw("V_TH", 0x7FFFFFFF), STATUS, CLEAR_STATUS, cfgw("K_V", 16), STATUS,
           CLEAR_STATUS, cfgw("K_I", 0xFFFFFFFF), STATUS, CLEAR_STATUS, cfgw("V_REST", -5),
           STATUS, cfgw("NEURONS", 3), STATUS, CLEAR_STATUS, cfgw(5, 1), STATUS, CLEAR_STATUS,
           cfgw("RESET_MODE", 2), STATUS, CLEAR_STATUS, cfgw("L3_W_BASE", 0x10000), STATUS,
           CLEAR_STATUS, cfgw(61, 1), STATUS, CLEAR_STATUS,
           cfgr("V_TH"), cfgr("V_REST"), cfgr("NEURONS"), cfgr("K_V"), cfgr("K_I"),
           cfgr("RESET_MODE"), cfgr("L3_W_BASE"), STATUS, cfgr(5), STATUS, CLEAR_STATUS,
           cfgr(-1), STATUS,
           op("nfu.tick", 64, 1), op("nfu.prop", 4, 0), STATUS, cfgw("STATUS", 2), STATUS,
           cfgw("STATUS", 0xFFFFFFF8), STATUS, cfgw("STATUS", 0xFFFFFFFF), STATUS]
    return ops


@pytest.mark.parametrize("model", MODELS)
def test_configuration_by_hand(model):
    rd, st = execute(model, configuration_ops())
    cfg = STATUS_CFG
    assert rd == [cfg, cfg, cfg, 0, cfg, cfg, cfg, cfg, cfg,
                  8388607, 0xFFFFFFFB, 64, 15, 15, 1, 0xFFFF, 0, 0, cfg, 0, cfg,
                  # tick beyond memory (mask 0) and layer 4 set RANGE and LAYER (with CFG
                  # from cfgr -1); STATUS is write-one-to-clear
                  0, STATUS_RANGE | STATUS_LAYER | cfg, STATUS_RANGE | STATUS_LAYER,
                  STATUS_RANGE | STATUS_LAYER, 0]
    assert st.registers[index_of("NEURONS")] == 64 and st.registers[index_of("V_REST")] == -5


# ---- layout, symbols, calling convention ------------------------------------------------------
@pytest.mark.parametrize("config", [NFUConfig(), WIDE, FAR], ids=["default", "wide", "far"])
def test_the_state_starts_at_the_golden_reset_state(config):
    table = Table([], seed=0)
    outcome, m, program = run_table(config, table, soft=True)
    assert outcome.reason == "exit"
    assert soft_state(config, m, program) == NFUModel(config).reset_state()


def test_every_operation_has_a_global_subroutine_and_every_field_an_array():
    c = NFUConfig()
    program = assemble([("nfu_soft.s", library(c))])
    symbols = {s.name: s for s in program.symbols}
    for key in ROWS:
        sym = symbols[f"nfu_soft_{key}"]
        assert (sym.binding, sym.kind, sym.section_name) == ("global", "func", ".text")
    sizes = dict.fromkeys(NEURON_FIELDS, c.neurons) | dict.fromkeys(SYNAPSE_FIELDS, c.synapses)
    sizes["cfg"] = len(NFUModel(c).reset_state().registers)
    base = symbols["nfu_soft_v"].value
    for k, f in enumerate(NEURON_FIELDS):          # contiguous, in field order
        assert symbols[f"nfu_soft_{f}"].value == base + 4 * c.neurons * k
    for name, count in sizes.items():
        sym = symbols[f"nfu_soft_{name}"]
        assert (sym.binding, sym.kind, sym.size) == ("global", "object", 4 * count), name
    assert set(ROWS) == {key_of(row) for row in NFU_ROWS}
    assert {"tick", "prop", "elig", "reward", "inject", "clear", "cfgr", "cfgw", "get_v",
            "set_cnt", "get_w", "set_e"} <= set(ROWS)


def test_call_moves_operands_in_parallel():
    assert call("tick", "s4", "s2", "s3") == [
        "mv a0, s2", "mv a1, s3", "call nfu_soft_tick", "mv s4, a0"]
    assert call("tick", "a0", "a1", "a0") == [
        "mv t0, a0", "mv a0, a1", "mv a1, t0", "call nfu_soft_tick"]
    assert call("prop", None, "t3", "a0") == ["mv a1, a0", "mv a0, t3", "call nfu_soft_prop"]
    assert call("inject", None, "a1", "a2") == ["mv a0, a1", "mv a1, a2", "call nfu_soft_inject"]
    assert call("get_dec", "zero", "x10", "zero") == ["call nfu_soft_get_dec"]
    assert call("set_w", None, "zero", "zero") == ["li a0, 0", "li a1, 0", "call nfu_soft_set_w"]
    assert call("cfgw", None, "a1", "zero", imm=-1) == [
        "mv a0, a1", "li a1, -1", "call nfu_soft_cfgw"]
    assert call("cfgr", "t2", "zero", "zero", imm=16) == [
        "li a1, 16", "call nfu_soft_cfgr", "mv t2, a0"]
    assert call("elig", None, "fp", "a1") == ["mv a0, fp", "call nfu_soft_elig"]
    assert set(CLOBBERED) == {"ra", "t0", "t1", "t2", "t3", "t4", "t5", "t6",
                              "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7"}


@pytest.mark.parametrize("args, message", [
    (("fire", None, "a0", "a1"), "no NFU operation 'fire'"),
    (("prop", "a0", "a0", "a1"), "nfu.prop writes no register"),
    (("tick", "a0", "q7", "a1"), "unknown register 'q7'"),
    (("cfgw", None, "a0", "a1"), "needs a 12-bit register index"),
    (("cfgr", "a0", "a0", "a1", 4096), "needs a 12-bit register index"),
])
def test_call_refuses_what_no_instruction_could_be(args, message):
    with pytest.raises(ValueError, match=message):
        call(*args)


def test_the_subroutines_touch_no_stack_and_no_callee_saved_register():
    """Every library instruction writes only caller-saved registers, and none uses sp."""
    from spikekal.isa.table import ABI_NAMES, decode

    program = assemble([("nfu_soft.s", library(WIDE))])
    text = next(s for s in program.sections if s.name == ".text")
    allowed = {n for n, name in enumerate(ABI_NAMES) if name in CLOBBERED[1:]} | {0}
    for k in range(0, len(text.data), 4):
        word = int.from_bytes(text.data[k:k + 4], "little")
        row = decode(word)
        assert row is not None and row.unit != "nfu", hex(word)
        if "rd" in row.operands:
            assert word >> 7 & 0x1F in allowed, (hex(text.addr + k), row.name)
        if "mem" in row.operands or row.unit in ("load", "store"):
            assert word >> 15 & 0x1F != 2, (hex(text.addr + k), row.name)


# ---- GNU as --------------------------------------------------------------------------------
LINK_LD = FIRMWARE / "link.ld"
DRIVER = """    .text
    .globl _start
_start:
    li a0, 3
    li a1, 4
    call nfu_soft_tick
    li a7, 93
    ecall
"""


@pytest.mark.parametrize("config", [NFUConfig(), WIDE], ids=["default", "wide"])
def test_gnu_as_assembles_the_library_to_the_same_bytes(config, tmp_path):
    """GNU as + ld (firmware link.ld) build the same image from the library as our assembler."""
    gas = require_tool("riscv64-unknown-elf-as")
    ld = require_tool("riscv64-unknown-elf-ld")
    objcopy = require_tool("riscv64-unknown-elf-objcopy")
    sources = [("driver.s", DRIVER), ("nfu_soft.s", library(config))]
    objects = []
    for name, text in sources:
        (tmp_path / name).write_text(text)
        obj = tmp_path / (name + ".o")
        subprocess.run([gas, "-march=rv32im_zicsr", "-mabi=ilp32", "-mno-relax", "-o",
                        str(obj), str(tmp_path / name)], check=True, capture_output=True)
        objects.append(str(obj))
    elf = tmp_path / "gnu.elf"
    subprocess.run([ld, "-m", "elf32lriscv", "-T", str(LINK_LD), "-o", str(elf), *objects],
                   check=True, capture_output=True)
    subprocess.run([objcopy, "-O", "binary", str(elf), str(tmp_path / "gnu.bin")], check=True)
    ours = assemble(sources)
    assert raw_binary(ours) == (tmp_path / "gnu.bin").read_bytes()
    gnu_symbols = {s.name: s.value for s in read_elf(elf).symbols}
    for s in ours.symbols:
        if s.name.startswith("nfu_soft_"):
            assert gnu_symbols[s.name] == s.value, s.name


# ---- coverage and the documented cycle table ---------------------------------------------------
class _Executed:
    """A commit-trace sink keeping only the pcs that ran."""

    def __init__(self):
        self.pcs = set()

    def append(self, row):
        self.pcs.add(row[0])


@pytest.mark.slow
def test_the_tests_execute_every_instruction_of_the_library():
    """The hand-worked vectors and a random sequence together run every instruction of the
    machine's default library, so no branch of it goes unchecked."""
    config = NFUConfig()
    ops = [o for build in HAND_VECTORS for o in build()]
    ops += RandomOps(config, 5).sequence(3000)
    table = Table(ops, seed=5)
    program = assemble([("ops.s", table.source(True)), ("nfu_soft.s", library_text(config))],
                       ram_size=RAM)
    m = Machine(RAM)
    m.load(program.entry, [program.image()])
    address = {s.name: s.value for s in program.symbols}["ops"]
    data = table.words()
    m.ram[address - RAM_BASE:address - RAM_BASE + len(data)] = data
    executed = _Executed()
    assert run(m, max_insns=50_000_000, trace=executed).reason == "exit"
    text = next(s for s in program.sections if s.name == ".text")
    missed = [f"{r.line}: {r.source.strip()}" for r in program.listing
              if r.file == "nfu_soft.s" and r.size and text.addr <= r.addr < text.addr + text.size
              and r.addr not in executed.pcs]
    assert not missed, "library lines never executed:\n" + "\n".join(missed)


DOCS = DOCS / "firmware.md"


def test_the_documented_cycle_table_is_current():
    text = DOCS.read_text()
    start = text.index("<!-- BEGIN GENERATED: nfu-soft-cycles -->\n") + len(
        "<!-- BEGIN GENERATED: nfu-soft-cycles -->\n")
    documented = text[start:text.index("<!-- END GENERATED: nfu-soft-cycles -->")]
    assert documented == format_cycle_table(cycle_table()) + "\n", \
        "docs/firmware.md: paste the table `python -m spikekal.analysis.software_nfu` prints"


def test_the_nfu_column_is_one_issue_cycle_plus_the_latency():
    """The cycle scenario measures what it names: the NFU figures equal 1 + the golden
    latency of the same operation in the same state (docs/isa.md formulas)."""
    rows = cycle_table()
    by_case = {(name, case): (nfu1, nfu8) for name, case, _, nfu1, nfu8, _ in rows}
    assert by_case[("tick", "9 neurons, all spike")] == (1 + 6 + 9, 1 + 6 + 2)
    assert by_case[("prop", "2 -> 4, 2 spikes")] == (1 + 3 + 2 * 4, 1 + 3 + 2)
    assert by_case[("elig", "2 x 3, both pre spike")] == (1 + 5 + 2 * 3, 1 + 5 + 2)
    assert by_case[("reward", "2 pre rows")] == (1 + 5 + 2, 1 + 5 + 1)
    assert by_case[("get_dec", "")] == (4, 4)
    assert all(soft > nfu1 for _, _, soft, nfu1, _, _ in rows)
