"""ISS machine behaviour: memory map and host device, halts and their outcomes, the
counter CSRs, the timing model, the instruction limit and self-modifying code."""
import pytest

from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME, CSRS
from spikekal.engines.iss import Machine, TimingModel, run
from spikekal.engines.iss.builder import Builder, execute
from spikekal.machine.memory_map import HOST_BASE, RAM_BASE
from tests.support.paths import DOCS

DATA = RAM_BASE + 0x1000


def csr_read(rd, name):
    return ("csrrs", rd, 0, 0, CSRS[name])


def emit(b, *ops):
    for name, rd, rs1, rs2, imm in ops:
        b.op(name, rd, rs1, rs2, imm)
    return b


# -- host device, exits ---------------------------------------------------------------------

def test_console_and_exit_through_the_host_device():
    out = bytearray()
    b = Builder().li("x5", HOST_BASE)
    for ch in b"ok\n":
        b.op("addi", "x6", imm=ch).op("sb", rs1="x5", rs2="x6")
    b.li("x6", 0x1234).op("sw", rs1="x5", rs2="x6", imm=4).op("addi", "a0", imm=1)
    _m, outcome = execute(b, console=out.append)
    assert bytes(out) == b"ok\n"
    assert (outcome.reason, outcome.code, outcome.status) == ("exit", 0x1234, 0x34)
    assert outcome.instret == 2 + 6 + 3  # the exit store retires; nothing after it runs
    assert outcome.pc == RAM_BASE + 4 * 10


def test_console_accepts_word_stores_and_prints_the_low_byte():
    out = bytearray()
    b = (Builder().li("x5", HOST_BASE).li("x6", 0x4142_4344).op("sw", rs1="x5", rs2="x6")
         .exit("zero"))
    execute(b, console=out.append)
    assert bytes(out) == b"D"


@pytest.mark.parametrize("store", ["sb", "sh"])
def test_console_takes_byte_and_halfword_stores_too(store):
    out = bytearray()
    b = Builder().li("x5", HOST_BASE).li("x6", 0x4142_4344).op(store, rs1="x5", rs2="x6")
    execute(b.exit("zero"), console=out.append)
    assert bytes(out) == b"D"


def test_host_trace_port_collects_words():
    b = Builder().li("x5", HOST_BASE).li("x6", 0xDEAD_BEEF).op("sw", rs1="x5", rs2="x6", imm=8)
    b.op("addi", "x6", imm=7).op("sw", rs1="x5", rs2="x6", imm=8).exit("zero")
    m, _ = execute(b)
    assert m.host_trace == [0xDEAD_BEEF, 7]


def test_ecall_exit_uses_a0_and_does_not_retire():
    _m, outcome = execute(Builder().li("a0", 0xFFFF_FFFF).exit())
    assert (outcome.reason, outcome.code, outcome.status) == ("exit", 0xFFFF_FFFF, 255)
    assert outcome.instret == 3 and outcome.pc == RAM_BASE + 12


@pytest.mark.parametrize("build, reason, addr", [
    (lambda b: b.op("addi", "a7", imm=64).op("ecall"), "ecall", None),
    (lambda b: b.op("ebreak"), "ebreak", None),
    (lambda b: b.word(0x0000_0000), "illegal", None),
    (lambda b: b.word(0xFFFF_FFFF), "illegal", None),
    (lambda b: b.word(encode(BY_NAME["fence"]) | 1 << 12), "illegal", None),  # fence.i: no Zifencei
    (lambda b: b.li("x5", DATA + 2).op("lw", "x6", "x5"), "misaligned-access", DATA + 2),
    (lambda b: b.li("x5", DATA + 1).op("lh", "x6", "x5"), "misaligned-access", DATA + 1),
    (lambda b: b.li("x5", DATA + 3).op("lhu", "x6", "x5"), "misaligned-access", DATA + 3),
    (lambda b: b.li("x5", DATA + 1).op("sw", rs1="x5", rs2="x5"), "misaligned-access", DATA + 1),
    (lambda b: b.li("x5", DATA + 1).op("sh", rs1="x5", rs2="x5"), "misaligned-access", DATA + 1),
    (lambda b: b.op("lw", "x6", "zero", imm=0), "bus-error", 0),
    (lambda b: b.li("x5", 0x2000_0000).op("sw", rs1="x5", rs2="x5"), "bus-error", 0x2000_0000),
    (lambda b: b.li("x5", RAM_BASE - 1).op("lb", "x6", "x5"), "bus-error", RAM_BASE - 1),
    (lambda b: b.li("x5", RAM_BASE + 0x40000).op("lbu", "x6", "x5"), "bus-error",
     RAM_BASE + 0x40000),
    (lambda b: b.li("x5", HOST_BASE).op("lw", "x6", "x5"), "bus-error", HOST_BASE),
    (lambda b: b.li("x5", HOST_BASE).op("sw", rs1="x5", rs2="x5", imm=12), "bus-error",
     HOST_BASE + 12),
    (lambda b: b.li("x5", HOST_BASE).op("sb", rs1="x5", rs2="x5", imm=4), "bus-error",
     HOST_BASE + 4),
])
def test_halts(build, reason, addr):
    b = build(Builder())
    halt_pc = b.pc - 4
    m, outcome = execute(b.exit("zero"))
    assert (outcome.reason, outcome.pc, outcome.addr) == (reason, halt_pc, addr)
    assert outcome.instret == (halt_pc - RAM_BASE) // 4
    assert outcome.word == m.fetch(halt_pc)


def test_misaligned_store_leaves_memory_unchanged():
    b = Builder().li("x5", DATA + 2).li("x6", 0xFFFF_FFFF).op("sw", rs1="x5", rs2="x6")
    m, outcome = execute(b)
    assert outcome.reason == "misaligned-access"
    assert m.ram[0x1000:0x1008] == bytes(8)


def test_fetch_outside_ram_is_a_bus_error_at_the_target():
    m, outcome = execute(Builder().li("x5", 0x1000).op("jalr", "ra", "x5", imm=0))
    assert (outcome.reason, outcome.pc, outcome.word) == ("bus-error", 0x1000, None)
    assert outcome.instret == 3 and m.regs[1] == RAM_BASE + 12


def test_running_off_the_end_of_ram_is_a_bus_error():
    m = Machine(ram_size=8)
    image = Builder().op("addi", "x5", imm=1).op("addi", "x6", imm=2).image()
    m.load(RAM_BASE, [(RAM_BASE, image)])
    outcome = run(m)
    assert (outcome.reason, outcome.pc, outcome.instret) == ("bus-error", RAM_BASE + 8, 2)


def test_misaligned_entry_point():
    m = Machine()
    m.load(RAM_BASE + 2, [(RAM_BASE, bytes(8))])
    assert run(m).reason == "misaligned-fetch"


# -- the instruction limit --------------------------------------------------------------------

def test_limit_is_an_outcome_with_the_next_pc():
    b = Builder().op("addi", "x5", imm=0).label("spin").op("addi", "x5", "x5", imm=1)
    b.op("jal", "zero", target="spin")
    for limit in (0, 1, 100, 10_001):
        m, outcome = execute(b, max_insns=limit)
        assert (outcome.reason, outcome.instret, outcome.status) == ("limit", limit, 124)
        expected_pc = RAM_BASE if limit == 0 else RAM_BASE + (4 if limit % 2 else 8)
        assert outcome.pc == expected_pc
        assert m.regs[5] == max(0, limit) // 2


def test_cycle_limit_stops_at_the_first_instruction_starting_at_or_after_it():
    # addi (1 cycle) + taken bne (1 + 1): instructions start at cycles 0, 1, 3, 4, 6, 7, 9,
    # 10, 12...; a limit between two starts stops at the later one
    b = Builder().label("spin").op("addi", "x5", "x5", imm=1).op("bne", rs1="x5", rs2="zero",
                                                                 target="spin")
    for max_cycles, instret, cycles in ((0, 0, 0), (1, 1, 1), (2, 2, 3), (10, 7, 10), (11, 8, 12)):
        m = Machine()
        m.load(RAM_BASE, [(RAM_BASE, b.image())])
        outcome = run(m, max_cycles=max_cycles)
        assert (outcome.reason, outcome.instret, outcome.cycles) == ("limit", instret, cycles)
        assert outcome.pc == RAM_BASE + 4 * (instret % 2)
        assert outcome.detail == f"limit of {max_cycles} cycles"


def test_a_cycle_limit_that_is_not_reached_changes_nothing():
    prog = Builder().li("x5", 300).label("loop").op("addi", "x5", "x5", imm=-1)
    prog.op("bne", rs1="x5", rs2="zero", target="loop").op("addi", "a0", imm=9).exit()
    fast, stepped = Machine(), Machine()
    for m in (fast, stepped):
        m.load(RAM_BASE, [(RAM_BASE, prog.image())])
    assert run(fast) == run(stepped, max_cycles=10_000)
    assert fast.regs == stepped.regs


def test_run_resumes_after_a_limit():
    prog = Builder().li("x5", 1000).label("loop").op("addi", "x5", "x5", imm=-1)
    prog.op("bne", rs1="x5", rs2="zero", target="loop").exit("x5")
    m = Machine()
    m.load(RAM_BASE, [(RAM_BASE, prog.image())])
    assert run(m, 777).reason == "limit"
    outcome = run(m)
    assert (outcome.reason, outcome.code, outcome.instret) == ("exit", 0, 2 + 2000 + 2)


# -- counters -----------------------------------------------------------------------------------

def test_instret_and_cycle_read_the_count_before_the_instruction():
    b = Builder().op("addi", "x5", imm=1).op("addi", "x5", imm=2)
    emit(b, csr_read("x6", "instret"), csr_read("x7", "cycle"), csr_read("x8", "instreth"),
         csr_read("x9", "cycleh"), csr_read("x12", "minstret"), csr_read("x13", "mcycle"))
    m, _ = execute(b.exit("zero"))
    assert m.regs[6:10] + m.regs[12:14] == [2, 3, 0, 0, 6, 7]  # no stalls: cycle == instret


def test_cycle_includes_timing_model_penalties():
    timing = TimingModel(branch_taken=3, jal=5, jalr=11, load_use=2, mul=1, div=7)
    b = Builder().li("x5", DATA).op("jal", "zero", target="a").label("a")   # +5
    b.op("auipc", "x11", imm=0).op("jalr", "zero", "x11", imm=8)          # +11, to the next
    b.op("beq", rs1="zero", rs2="zero", target="b").label("b")             # taken +3
    b.op("bne", rs1="zero", rs2="zero", target="c").label("c")             # not taken
    b.op("lw", "x6", "x5").op("add", "x7", "x6", "x6")                     # load-use +2
    b.op("lw", "x6", "x5").op("add", "x7", "x5", "x5")                     # independent
    b.op("mul", "x7", "x7", "x7").op("divu", "x7", "x7", "x5")             # +1 +7
    emit(b, csr_read("x8", "cycle"), csr_read("x9", "instret"))
    m, outcome = execute(b.exit("zero"), timing=timing)
    assert m.regs[9] == 14
    assert m.regs[8] == 13 + 5 + 11 + 3 + 2 + 1 + 7
    assert outcome.cycles == outcome.instret + 29


@pytest.mark.parametrize("load", ["lb", "lbu", "lh", "lhu", "lw"])
def test_every_load_width_adds_one_cycle_per_load_use(load):
    """Three load-use pairs cost three cycles more than the same code whose loads no
    instruction right after reads (the stalls add up, for every width)."""
    def program(reader):
        b = Builder().li("x5", DATA).op("addi", "x8", imm=1)
        for _ in range(3):
            b.op(load, "x6", "x5").op("addi", "x7", reader, imm=1)
        return b.exit("zero")
    _, dependent = execute(program("x6"))
    _, independent = execute(program("x8"))
    assert dependent.instret == independent.instret
    assert dependent.cycles - independent.cycles == 3


def test_load_followed_by_store_of_the_loaded_value_is_a_load_use():
    b = Builder().li("x5", DATA).op("lw", "x6", "x5").op("sw", rs1="x5", rs2="x6", imm=4)
    _, outcome = execute(b.exit("zero"))
    assert outcome.cycles == outcome.instret + 1
    b = Builder().li("x5", DATA).op("lw", "zero", "x5").op("add", "x6", "zero", "zero")
    _, outcome = execute(b.exit("zero"))
    assert outcome.cycles == outcome.instret  # x0 carries no dependency


def test_writes_to_machine_counters_are_read_by_the_next_instruction():
    b = Builder().li("x5", 100).op("csrrw", "x12", rs1="x5", imm=CSRS["minstret"])
    emit(b, csr_read("x6", "minstret"), csr_read("x7", "instret"))
    b.li("x5", 1000).op("csrrw", "zero", rs1="x5", imm=CSRS["mcycle"])
    emit(b, csr_read("x8", "cycle"), csr_read("x9", "mcycle"))
    m, _ = execute(b.exit("zero"))
    assert m.regs[12] == 2          # csrrw returns the old value
    assert m.regs[6:10] == [100, 101, 1000, 1001]


def test_counter_high_halves_carry_and_can_be_written():
    b = Builder().li("x5", 0xFFFF_FFFF).op("csrrw", "zero", rs1="x5", imm=CSRS["minstret"])
    emit(b, csr_read("x6", "minstret"), csr_read("x7", "minstreth"), csr_read("x8", "instret"))
    b.op("addi", "x5", imm=7).op("csrrw", "zero", rs1="x5", imm=CSRS["mcycleh"])
    emit(b, csr_read("x9", "cycleh"))
    m, _ = execute(b.exit("zero"))
    assert m.regs[6:10] == [0xFFFF_FFFF, 1, 1, 7]


def test_set_and_clear_forms_and_immediates():
    b = Builder().op("csrrwi", "zero", rs1=0b10100, imm=CSRS["minstret"])  # minstret = 20
    b.op("csrrsi", "x6", rs1=0b00011, imm=CSRS["minstret"])               # reads 20, sets -> 23
    b.op("addi", "x5", imm=0b110).op("csrrc", "x7", rs1="x5", imm=CSRS["minstret"])  # reads 23+1
    emit(b, csr_read("x8", "minstret"))
    m, _ = execute(b.exit("zero"))
    # after csrrsi the next instruction sees 23, addi retires (24), csrrc reads 24 and
    # clears bits 1-2: 24 = 0b11000 -> 0b11000; the next read sees it.
    assert m.regs[6:9] == [20, 24, 24]


@pytest.mark.parametrize("name, rs1, imm_form", [
    ("csrrw", 0, False), ("csrrs", 5, False), ("csrrc", 5, False), ("csrrwi", 0, True),
    ("csrrsi", 1, True), ("csrrci", 1, True),
])
@pytest.mark.parametrize("csr", ["cycle", "instret", "cycleh", "instreth"])
def test_writing_a_read_only_counter_is_illegal(name, rs1, imm_form, csr):
    b = Builder().li("x5", 3).op(name, "x6", rs1=rs1, imm=CSRS[csr])
    m, outcome = execute(b.exit("zero"))
    assert (outcome.reason, outcome.pc, m.regs[6]) == ("illegal", RAM_BASE + 8, 0)


def test_read_forms_of_read_only_counters_are_legal():
    b = (Builder().op("csrrs", "x6", rs1=0, imm=CSRS["cycle"])
         .op("csrrci", "x7", rs1=0, imm=CSRS["instret"]))
    _, outcome = execute(b.exit("zero"))
    assert outcome.reason == "exit"


def test_unimplemented_csr_is_illegal():
    _, outcome = execute(Builder().op("csrrs", "x6", rs1=0, imm=0x300).exit("zero"))  # mstatus
    assert (outcome.reason, outcome.pc) == ("illegal", RAM_BASE)


# -- the code cache -------------------------------------------------------------------------------

def test_self_modifying_code_runs_the_new_instruction():
    new_word = encode(BY_NAME["addi"], 10, 10, imm=100)
    b = Builder().li("a0", 0).li("x6", new_word).li("x7", 2)
    b.label("loop").op("addi", "a0", "a0", imm=1)          # overwritten after the first pass
    b.op("auipc", "x5", imm=0).op("sw", rs1="x5", rs2="x6", imm=-4)
    b.op("addi", "x7", "x7", imm=-1).op("bne", rs1="x7", rs2="zero", target="loop").exit()
    _, outcome = execute(b)
    assert outcome.code == 1 + 100


def test_byte_store_into_code_invalidates_the_word():
    # Overwrite the top byte (imm[11:4]) of "addi a0, a0, 1" with 0x05: "addi a0, a0, 0x51".
    b = Builder().li("a0", 0).li("x6", 0x05).li("x7", 2)
    b.label("loop").op("addi", "a0", "a0", imm=1)
    b.op("auipc", "x5", imm=0).op("sb", rs1="x5", rs2="x6", imm=-1)
    b.op("addi", "x7", "x7", imm=-1).op("bne", rs1="x7", rs2="zero", target="loop").exit()
    assert execute(b)[1].code == 1 + 0x51


def test_ecall_reads_a7_and_a0_for_the_load_use_rule():
    # li (2) + addi a7 (1) + lw of a zero word (1), then ecall: a load into a0 or a7 just
    # before it stalls one cycle (the core reads both for ecall), one into x6 does not
    for loaded, reason, stall in (("a0", "exit", 1), ("a7", "ecall", 1), ("x6", "exit", 0)):
        b = Builder().li("x5", DATA).op("addi", "a7", imm=93).op("lw", loaded, "x5").op("ecall")
        outcome = execute(b)[1]
        assert (outcome.reason, outcome.instret, outcome.cycles) == (reason, 4, 4 + stall), loaded


def test_store_after_a_load_updates_the_loads_look_ahead():
    # The load-use penalty of "lw x6" depends on the next word, which the loop rewrites
    # from an independent addi into "add x7, x6, x6": only the second pass stalls.
    new_word = encode(BY_NAME["add"], 7, 6, 6)
    b = Builder().li("x5", DATA).li("x8", new_word).li("x9", 2)
    b.label("loop").op("lw", "x6", "x5").op("addi", "x7", imm=0)
    b.op("auipc", "x10", imm=0).op("sw", rs1="x10", rs2="x8", imm=-4)
    b.op("addi", "x9", "x9", imm=-1).op("bne", rs1="x9", rs2="zero", target="loop").exit("zero")
    _, outcome = execute(b, timing=TimingModel(branch_taken=0, jal=0, jalr=0, load_use=1))
    assert outcome.reason == "exit"
    assert outcome.cycles == outcome.instret + 1


def test_reloading_an_image_drops_stale_translations():
    m = Machine()
    m.load(RAM_BASE, [(RAM_BASE, Builder().op("addi", "a0", imm=1).exit().image())])
    assert run(m).code == 1
    m.load(RAM_BASE, [(RAM_BASE, Builder().op("addi", "a0", imm=2).exit().image())])
    m.instret = 0
    assert run(m).code == 2


def test_bad_ram_size_is_a_user_error():
    from spikekal.errors import UserError
    for size in (0, 6, (1 << 31) + 4):
        with pytest.raises(UserError, match="RAM size"):
            Machine(ram_size=size)


def test_the_outcome_table_of_docs_iss_lists_every_reason_with_its_status():
    """docs/iss.md's "Outcomes and exit statuses" table is derived from ``Reason``."""
    import re

    from spikekal.machine.outcome import Reason

    text = (DOCS / "iss.md").read_text()
    rows = dict(re.findall(r"^\| `([a-z-]+)` \| (\d+|code & 0xFF) \|", text, re.M))
    assert rows == {reason.value: str(reason.status) if reason.status is not None
                    else "code & 0xFF" for reason in Reason}
