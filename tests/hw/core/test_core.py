"""The RV32IM core under pysim: results against the RISC-V specification, hazards and timing.

Programs are assembled with ``spikekal.toolchain.asm``; expected values are computed here from
the specification's definitions (Python integers), expected cycles from the pipeline's
cost model in docs/core.md.
"""
from itertools import pairwise

import pytest
from amaranth.sim import Simulator

from spikekal.hw.core.decoder import UNITS, Decoder
from spikekal.hw.core.divider import EXTRA_CYCLES
from spikekal.hw.core.multiplier import EXTRA_CYCLES as MULTIPLY_EXTRA
from spikekal.hw.core.layouts import Unit
from spikekal.isa.encoding import encode
from spikekal.isa.table import INSTRUCTIONS, REGISTERS as R
from tests.support.bits import M32, signed32
from tests.support.core_asm import EXIT, final_registers, retire_cycles, run_asm
from tests.support.isa_suite import muldiv_reference

INT_MIN = 0x8000_0000


def test_decoder_follows_the_table():
    """Every table row decodes to its own unit; a word no row matches is ILLEGAL."""
    dut = Decoder()
    words = [(encode(row, 1, 2, 3, 4), UNITS[row.unit]) for row in INSTRUCTIONS
             if row.unit != "nfu"]
    words += [(0x0000_0000, Unit.ILLEGAL), (0xFFFF_FFFF, Unit.ILLEGAL),
              (0x0000_100F, Unit.ILLEGAL)]  # fence.i is not in the table

    async def bench(ctx):
        for word, unit in words:
            ctx.set(dut.insn, word)
            assert ctx.get(dut.dec.unit) == unit, hex(word)

    sim = Simulator(dut)
    sim.add_testbench(bench)
    sim.run()


def test_decoder_recognises_the_counter_csrs():
    """csrrs rd, CSR, x0 for the privileged spec's counter numbers (cycle 0xC00, time
    0xC01 is not a counter here, instret 0xC02, their high halves at +0x80, the
    machine copies 0xB00/0xB02/0xB80/0xB82); mstatus 0x300 is none of them."""
    expected = {0xC00: (1, 1, 0), 0xC02: (1, 0, 0), 0xC80: (1, 1, 1), 0xC82: (1, 0, 1),
                0xB00: (1, 1, 0), 0xB02: (1, 0, 0), 0xB80: (1, 1, 1), 0xB82: (1, 0, 1),
                0xC01: (0, 0, 0), 0x300: (0, 0, 0)}
    dut = Decoder()

    async def bench(ctx):
        for number, fields in expected.items():
            ctx.set(dut.insn, number << 20 | 2 << 12 | 10 << 7 | 0x73)   # csrrs a0, n, x0
            got = (ctx.get(dut.dec.csr_known), ctx.get(dut.dec.csr_cycle),
                   ctx.get(dut.dec.csr_high))
            assert got == fields, hex(number)

    sim = Simulator(dut)
    sim.add_testbench(bench)
    sim.run()


def test_alu_results_match_the_specification():
    a, b = 0x12345678, (-7) & M32
    result = run_asm(f"""
        li s0, {a:#x}
        li s1, -7
        add a0, s0, s1
        sub a1, s0, s1
        sll a2, s0, s1
        slt a3, s1, s0
        sltu a4, s1, s0
        xor a5, s0, s1
        srl a6, s1, s0
        sra a7, s1, s0
        or t0, s0, s1
        and t1, s0, s1
        addi t2, s1, -2048
        slti t3, s1, -6
        sltiu t4, s1, -6
        xori t5, s0, -1
        srai s2, s1, 1
        srli s3, s1, 31
        slli s4, s0, 4
        lui s5, 0xabcde
        andi s7, s0, 0x0f0
        ori s8, s0, -16
        addi zero, s0, 1
        add s9, zero, zero
    """ + EXIT)
    regs = final_registers(result)
    expected = {
        "a0": (a + b) & M32, "a1": (a - b) & M32, "a2": (a << (b & 31)) & M32,
        "a3": int(signed32(b) < signed32(a)), "a4": int(b < a), "a5": a ^ b,
        "a6": b >> (a & 31), "a7": (signed32(b) >> (a & 31)) & M32, "t0": a | b, "t1": a & b,
        "t2": (b - 2048) & M32, "t3": 1, "t4": int(b < ((-6) & M32)), "t5": a ^ M32,
        "s2": (signed32(b) >> 1) & M32, "s3": 1, "s4": (a << 4) & M32, "s5": 0xABCDE000,
        "s7": a & 0xF0, "s8": a | 0xFFFF_FFF0,
    }
    assert {name: regs.get(R[name]) for name in expected} == expected
    assert regs[R["s9"]] == 0   # the write to x0 was dropped
    assert all(not r.trap for r in result.retired)


def test_auipc_and_links_use_the_instruction_pc():
    result = run_asm("""
        auipc a0, 1
        jal ra, 1f
    1:  jalr t0, 0(ra)
    """ + EXIT, max_cycles=100)
    by_reg = {r.rd_addr: r for r in result.retired if r.rd_addr}
    assert by_reg[R["a0"]].rd_wdata == by_reg[R["a0"]].pc + 0x1000
    assert by_reg[R["ra"]].rd_wdata == by_reg[R["ra"]].pc + 4
    assert by_reg[R["t0"]].rd_wdata == by_reg[R["t0"]].pc + 4


def test_forwarding_from_one_and_two_instructions_back_without_stalls():
    result = run_asm("""
        li a0, 1
    start:
        add a0, a0, a0
        add a0, a0, a0
        add a1, a0, a0
        add a2, a0, a1
        add a3, a2, a0
        sub a4, a3, a3
    """ + EXIT)
    regs = final_registers(result)
    assert [regs[R[n]] for n in ("a0", "a1", "a2", "a3", "a4")] == [4, 8, 12, 16, 0]
    start = result.retired[1].pc
    cycles = retire_cycles(result, start, 6)
    assert [c - cycles[0] for c in cycles] == [0, 1, 2, 3, 4, 5]  # CPI 1


def test_load_use_stalls_one_cycle_only_when_the_next_instruction_reads_the_load():
    result = run_asm("""
        la t0, data
        lw a0, 0(t0)
        addi a1, a0, 1
        lw a2, 4(t0)
        nop
        addi a3, a2, 1
        lw a4, 8(t0)
        sw a4, 12(t0)
        lw a5, 12(t0)
        lw zero, 0(t0)
        addi a6, zero, 3
    """ + EXIT + """
        .data
    data: .word 100, 200, 300, 0
    """)
    regs = final_registers(result)
    assert [regs[R[n]] for n in ("a0", "a1", "a2", "a3", "a4", "a5", "a6")] == \
        [100, 101, 200, 201, 300, 300, 3]
    first_load = result.retired[2].pc   # after the two-instruction la
    cycles = retire_cycles(result, first_load, 10)
    gaps = [later - earlier for earlier, later in pairwise(cycles)]
    # lw>addi stalls; lw>nop, nop>addi, addi>lw do not; lw>sw(data) stalls; a load
    # to x0 does not make its reader of x0 stall
    assert gaps == [2, 1, 1, 1, 1, 2, 1, 1, 1]


@pytest.mark.parametrize("load, value", [("lb", 0xFFFF_FF80), ("lbu", 0x80), ("lh", 0xFFFF_FF80),
                                         ("lhu", 0xFF80), ("lw", 0xFFFF_FF80)])
def test_every_load_kind_stalls_its_reader(load, value):
    """Each load width, not only lw, makes the next instruction wait for the data (a
    missed stall would forward the address, or read the stale register)."""
    result = run_asm(f"""
        la t0, data
        {load} a0, 0(t0)
        addi a1, a0, 1
    """ + EXIT + """
        .data
    data: .word 0xffffff80
    """)
    assert final_registers(result)[R["a1"]] == (value + 1) & 0xFFFF_FFFF
    load_pc = result.retired[2].pc   # after the two-instruction la
    first, second = retire_cycles(result, load_pc, 2)
    assert second - first == 2


def test_a_stalled_instruction_keeps_its_other_operand():
    """During a load-use stall the word behind reads other registers; the stalled
    store must still use its own base register and the loaded data."""
    result = run_asm("""
        la t0, data
        li a2, 0x100
        lw a0, 0(t0)
        sw a0, 4(t0)
        add a1, a2, a2
        lw a3, 4(t0)
    """ + EXIT + """
        .data
    data: .word 77, 0
    """)
    store = next(r for r in result.retired if r.mem_wmask and r.mem_addr != 0x10000004)
    assert (store.mem_addr, store.mem_wdata) == (final_registers(result)[R["t0"]] + 4, 77)
    assert final_registers(result)[R["a3"]] == 77


def test_byte_and_halfword_loads_and_stores():
    result = run_asm("""
        la t0, data
        li t1, 0x80
        sb t1, 1(t0)
        li t1, -2
        sh t1, 2(t0)
        lb a0, 1(t0)
        lbu a1, 1(t0)
        lh a2, 2(t0)
        lhu a3, 2(t0)
        lw a4, 0(t0)
        lb a5, 0(t0)
    """ + EXIT + """
        .data
    data: .word 0x11223344
    """)
    regs = final_registers(result)
    assert [regs[R[n]] for n in ("a0", "a1", "a2", "a3", "a4", "a5")] == \
        [0xFFFF_FF80, 0x80, 0xFFFF_FFFE, 0xFFFE, 0xFFFE8044, 0x44]
    stores = [r for r in result.retired if r.mem_wmask]
    assert [(r.mem_wmask, r.mem_wdata) for r in stores[:2]] == [(0b0001, 0x80), (0b0011, 0xFFFE)]
    loads = [r for r in result.retired if r.mem_rmask]
    assert [(r.mem_rmask, r.mem_rdata) for r in loads] == \
        [(1, 0x80), (1, 0x80), (3, 0xFFFE), (3, 0xFFFE), (15, 0xFFFE8044), (1, 0x44)]


BRANCH_CASES = [(a, b) for a in (0, 1, -1, INT_MIN, 0x7FFF_FFFF) for b in (0, 1, -1, INT_MIN)]
CONDITIONS = {
    "beq": lambda a, b: a == b, "bne": lambda a, b: a != b,
    "blt": lambda a, b: signed32(a) < signed32(b), "bge": lambda a, b: signed32(a) >= signed32(b),
    "bltu": lambda a, b: a < b, "bgeu": lambda a, b: a >= b,
}


def test_branch_conditions():
    lines, expected = [], []
    for i, (name, cond) in enumerate(CONDITIONS.items()):
        for j, (a, b) in enumerate(BRANCH_CASES):
            label = f"skip_{i}_{j}"
            lines += [f"li t0, {a & M32:#x}", f"li t1, {b & M32:#x}", "li a0, 0",
                      f"{name} t0, t1, {label}", "li a0, 1", f"{label}:", "sw a0, 0(s0)"]
            expected.append(0 if cond(a & M32, b & M32) else 1)
    result = run_asm("la s0, data\n" + "\n".join(lines) + EXIT + ".data\ndata: .word 0\n",
                     max_cycles=20000)
    stores = [r.mem_wdata for r in result.retired if r.mem_wmask and r.mem_addr != 0x10000004]
    assert stores == expected


def test_taken_branches_and_jumps_cost_one_bubble():
    result = run_asm("""
        li a0, 0
        li a1, 3
    loop:
        addi a0, a0, 1
        bne a0, a1, loop
        jal ra, func
        addi a3, zero, 1
    """ + EXIT + """
    func:
        addi a2, zero, 9
        jalr zero, 0(ra)
    """)
    records = result.retired
    gap = {}
    for earlier, later in pairwise(records):
        gap.setdefault(earlier.insn & 0x7F, []).append(later.cycle - earlier.cycle)
    assert gap[0b1100011] == [2, 2, 1]        # bne taken, taken, not taken
    assert gap[0b1101111] == [2]              # jal
    assert gap[0b1100111] == [2]              # jalr
    regs = final_registers(result)
    assert regs[R["a0"]] == 3 and regs[R["a2"]] == 9 and regs[R["a3"]] == 1


MULDIV_OPERANDS = [(7, 3), (-7, 3), (7, -3), (-7, -3), (INT_MIN, -1), (INT_MIN, 1), (5, 0),
                   (-5, 0), (0, 0), (-1, -1), (0x7FFF_FFFF, 0x7FFF_FFFF), (INT_MIN, INT_MIN),
                   (0x1234_5678, 0x9ABC_DEF0), (1, INT_MIN)]


def test_multiply_and_divide_corner_cases():
    names = ["mul", "mulh", "mulhsu", "mulhu", "div", "divu", "rem", "remu"]
    lines, expected = [], []
    for a, b in MULDIV_OPERANDS:
        lines += [f"li a0, {a & M32:#x}", f"li a1, {b & M32:#x}"]
        for name in names:
            lines.append(f"{name} a2, a0, a1")
            expected.append(muldiv_reference(name, a & M32, b & M32))
    result = run_asm("\n".join(lines) + EXIT, max_cycles=20000)
    got = [r.rd_wdata for r in result.retired if r.insn >> 25 == 1 and r.insn & 0x7F == 0x33]
    assert got == expected


def test_divide_occupies_execute_for_34_cycles_and_result_forwards():
    result = run_asm("""
        li a0, 100
        li a1, 7
        div a2, a0, a1
        addi a3, a2, 1
    """ + EXIT)
    div = next(i for i, r in enumerate(result.retired) if r.insn >> 25 == 1)
    records = result.retired
    assert EXTRA_CYCLES == 33      # the figure docs/core.md and the ISS timing model use
    assert records[div].cycle - records[div - 1].cycle == 1 + EXTRA_CYCLES
    assert records[div + 1].cycle - records[div].cycle == 1
    assert records[div + 1].rd_wdata == 15


def test_multiply_occupies_execute_for_2_cycles_and_result_forwards():
    """Each of the four multiplies takes one extra cycle, back to back and with its result
    used at once by the next instruction."""
    result = run_asm("""
        li a0, -3
        li a1, 5
        mul a2, a0, a1
        mulh a3, a2, a1
        mulhsu a4, a0, a1
        mulhu a5, a0, a1
        addi a6, a5, 1
    """ + EXIT)
    records = result.retired
    first = next(i for i, r in enumerate(records) if r.insn >> 25 == 1)
    assert MULTIPLY_EXTRA == 1     # the figure docs/core.md and the ISS timing model use
    for k in range(first, first + 4):
        assert records[k].cycle - records[k - 1].cycle == 1 + MULTIPLY_EXTRA
    assert records[first + 4].cycle - records[first + 3].cycle == 1
    assert [r.rd_wdata for r in records[first:first + 5]] == [
        -15 & M32, -1 & M32, -1 & M32, 4, 5]


def test_counters_follow_the_cycle_model():
    result = run_asm("""
        rdcycle a0
        rdcycle a1
        nop
        rdcycle a2
        rdinstret a3
        j 1f
    1:  rdcycle a4
        li t0, 7
        div t1, t0, t0
        rdcycle a5
        rdcycleh a6
        rdinstreth a7
        li t0, 1000
        csrw mcycle, t0
        rdcycle s0
        li t0, 50
        csrw minstret, t0
        rdinstret s1
        li t0, 9
        csrw mcycleh, t0
        csrr s2, mcycleh
        csrr s3, minstreth
    """ + EXIT)
    regs = final_registers(result)
    v = {n: regs[R[n]] for n in ("a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7",
                                 "s0", "s1", "s2", "s3")}
    assert v["a0"] == 0                   # the counter starts at -PIPELINE_FILL
    assert v["a1"] - v["a0"] == 1 and v["a2"] - v["a1"] == 2
    assert v["a3"] == 4                   # four instructions retired before it
    assert v["a4"] - v["a2"] == 1 + 1 + 2  # rdinstret, j (+1 bubble), then rdcycle
    assert v["a5"] - v["a4"] == 1 + 34 + 1  # li, div (34 cycles), rdcycle
    assert (v["a6"], v["a7"]) == (0, 0)
    assert v["s0"] == 1000 and v["s1"] == 50
    assert (v["s2"], v["s3"]) == (9, 0)


@pytest.mark.parametrize("source", [
    "csrw cycle, t0",          # a read-only counter written
    "csrrs a0, instret, t0",   # csrrs with rs1 != x0 writes
    "csrr a0, 0x300",          # mstatus: not implemented
])
def test_csr_accesses_outside_the_counters_are_illegal(source):
    result = run_asm("li t0, 1\n" + source + EXIT)
    assert result.halt.halt.name == "ILLEGAL" and result.halt.trap
    assert result.halt.halt_value == result.halt.insn


def test_synthesis_tops_convert_to_rtlil():
    """The core tops ``spikekal.hw.core.synth_tops`` synthesises elaborate and export
    (the NFU one is the SoC's pair, simulated in test_soc)."""
    from amaranth.back import rtlil

    from spikekal.hw.core.synth_tops import TOPS, CoreTop

    for options in (TOPS["core"], TOPS["core+retire"]):
        top = CoreTop(**options)
        assert ("retire" in top.signature.members) == options["trace"]
        assert "module \\top\n" in rtlil.convert(top, name="top")


def test_instret_carries_into_its_high_half_between_reads():
    """A read of either half of instret counts the instruction ahead, carry included: from
    0xFFFFFFFE, two retirements take the low half through zero and the high half to 1;
    from all ones, one retirement wraps both halves to zero."""
    result = run_asm("""
        li t0, -2
        csrw minstret, t0
        rdinstret a0
        rdinstreth a1
        rdinstreth a2
        rdinstret a3
        li t0, -1
        csrw minstret, t0
        csrw minstreth, t0
        rdinstreth a4
        rdinstret a5
    """ + EXIT)
    regs = final_registers(result)
    v = [regs[R[n]] for n in ("a0", "a1", "a2", "a3", "a4", "a5")]
    # the write sets the counter; each later instruction counts once before the next read
    assert v[:4] == [0xFFFFFFFE, 0, 1, 1]
    # all ones in both halves: the read after the write sees it, the next one the wrap
    assert v[4:] == [0xFFFFFFFF, 0]
