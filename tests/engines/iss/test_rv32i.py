"""RV32I semantics on the ISS, instruction by instruction, against hand-worked values
from the RISC-V unprivileged specification (chapter 2)."""
import pytest

from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME
from spikekal.engines.iss.builder import Builder, execute
from spikekal.machine.memory_map import RAM_BASE

DATA = RAM_BASE + 0x1000


def r_type(op, a, b):
    """x7 = op(x5 = a, x6 = b)."""
    m, outcome = execute(Builder().li("x5", a).li("x6", b).op(op, "x7", "x5", "x6").exit("zero"))
    assert outcome.reason == "exit", outcome
    return m.regs[7]


def i_type(op, a, imm):
    """x7 = op(x5 = a, imm)."""
    m, outcome = execute(Builder().li("x5", a).op(op, "x7", "x5", imm=imm).exit("zero"))
    assert outcome.reason == "exit", outcome
    return m.regs[7]


@pytest.mark.parametrize("op, a, b, expected", [
    ("add", 0xFFFF_FFFF, 1, 0),                      # wraps modulo 2^32
    ("add", 0x7FFF_FFFF, 1, 0x8000_0000),
    ("sub", 0, 1, 0xFFFF_FFFF),
    ("sub", 0x8000_0000, 1, 0x7FFF_FFFF),
    ("sll", 1, 31, 0x8000_0000),
    ("sll", 1, 32, 1),                               # shift amount = rs2[4:0]
    ("sll", 1, 33, 2),
    ("sll", 0x8000_0001, 1, 2),
    ("srl", 0x8000_0000, 31, 1),
    ("srl", 0x8000_0000, 32, 0x8000_0000),
    ("srl", 0xF000_0000, 0xFFFF_FFE4, 0x0F00_0000),  # 0x...E4 & 31 = 4
    ("sra", 0x8000_0000, 31, 0xFFFF_FFFF),
    ("sra", 0x8000_0000, 4, 0xF800_0000),
    ("sra", 0x8000_0000, 32, 0x8000_0000),
    ("sra", 0x4000_0000, 30, 1),
    ("slt", 0xFFFF_FFFF, 0, 1),                      # -1 < 0
    ("slt", 0, 0xFFFF_FFFF, 0),
    ("slt", 0x8000_0000, 0x7FFF_FFFF, 1),
    ("slt", 5, 5, 0),
    ("sltu", 0xFFFF_FFFF, 0, 0),
    ("sltu", 0, 0xFFFF_FFFF, 1),
    ("xor", 0xF0F0_F0F0, 0xFF00_FF00, 0x0FF0_0FF0),
    ("or", 0xF0F0_F0F0, 0xFF00_FF00, 0xFFF0_FFF0),
    ("and", 0xF0F0_F0F0, 0xFF00_FF00, 0xF000_F000),
])
def test_register_register(op, a, b, expected):
    assert r_type(op, a, b) == expected


@pytest.mark.parametrize("op, a, imm, expected", [
    ("addi", 0, -1, 0xFFFF_FFFF),
    ("addi", 0xFFFF_FFFF, 1, 0),
    ("addi", 5, -2048, (5 - 2048) & 0xFFFF_FFFF),
    ("slti", 0xFFFF_FFFF, 0, 1),
    ("slti", 0, -1, 0),
    ("slti", 0x8000_0000, -2048, 1),
    ("sltiu", 5, -1, 1),          # imm sign-extends to 0xFFFFFFFF, then compares unsigned
    ("sltiu", 0, 1, 1),           # seqz
    ("sltiu", 1, 1, 0),
    ("xori", 0x1234_5678, -1, 0xEDCB_A987),   # not
    ("xori", 0x0000_00FF, 0x0F0, 0x0000_000F),
    ("ori", 0, -2048, 0xFFFF_F800),
    ("ori", 0x1000_0000, 0x7FF, 0x1000_07FF),
    ("andi", 0xFFFF_FFFF, 0x7FF, 0x7FF),
    ("andi", 0x1234_5678, -16, 0x1234_5670),
    ("slli", 1, 31, 0x8000_0000),
    ("slli", 0xFFFF_FFFF, 4, 0xFFFF_FFF0),
    ("srli", 0x8000_0000, 31, 1),
    ("srli", 0xFFFF_FFFF, 0, 0xFFFF_FFFF),
    ("srai", 0x8000_0000, 1, 0xC000_0000),
    ("srai", 0x7FFF_FFFF, 31, 0),
    ("srai", 0xFFFF_FF00, 4, 0xFFFF_FFF0),
])
def test_register_immediate(op, a, imm, expected):
    assert i_type(op, a, imm) == expected


def test_shift_immediate_with_shamt_bit5_is_illegal():
    # RV32: slli/srli/srai with imm[5] = 1 are reserved encodings.
    word = encode(BY_NAME["slli"], 7, 5, imm=1) | 1 << 25
    _m, outcome = execute(Builder().word(word))
    assert (outcome.reason, outcome.pc, outcome.instret) == ("illegal", RAM_BASE, 0)


def test_lui_and_auipc():
    b = (Builder().op("lui", "x5", imm=0xABCDE).op("auipc", "x6", imm=0x1)
         .op("auipc", "x7", imm=0xFFFFF))
    m, _ = execute(b.exit("zero"))
    assert m.regs[5] == 0xABCD_E000
    assert m.regs[6] == RAM_BASE + 4 + 0x1000
    assert m.regs[7] == (RAM_BASE + 8 - 0x1000) & 0xFFFF_FFFF


def test_writes_to_x0_are_discarded():
    b = (Builder().op("addi", "zero", "zero", imm=5).op("lui", "zero", imm=1)
         .li("x5", DATA).li("x6", 77).op("sw", rs1="x5", rs2="x6")
         .op("lw", "zero", "x5").op("jal", "zero", target="next").label("next")
         .op("add", "x7", "zero", "zero").op("addi", "x8", "zero", imm=0).exit("zero"))
    m, outcome = execute(b)
    assert outcome.reason == "exit"
    assert m.regs[0] == 0 and m.regs[7] == 0 and m.regs[8] == 0


def _memory_program(store_value, load_op, offset):
    return (Builder().li("x5", DATA).li("x6", store_value).op("sw", rs1="x5", rs2="x6")
            .op(load_op, "x7", "x5", imm=offset).exit("zero"))


@pytest.mark.parametrize("load_op, offset, expected", [
    ("lb", 0, 0xFFFF_FFF3), ("lb", 1, 0xFFFF_FFF2), ("lb", 2, 0x0000_0001),
    ("lb", 3, 0xFFFF_FF80), ("lbu", 0, 0xF3), ("lbu", 3, 0x80),
    ("lh", 0, 0xFFFF_F2F3), ("lh", 2, 0xFFFF_8001), ("lhu", 0, 0xF2F3), ("lhu", 2, 0x8001),
    ("lw", 0, 0x8001_F2F3),
])
def test_load_sign_and_zero_extension(load_op, offset, expected):
    m, _ = execute(_memory_program(0x8001_F2F3, load_op, offset))
    assert m.regs[7] == expected


def test_positive_bytes_and_halves_are_not_sign_extended():
    m, _ = execute(_memory_program(0x7F01_7F7F, "lb", 0))
    assert m.regs[7] == 0x7F
    m, _ = execute(_memory_program(0x7F01_7F7F, "lh", 2))
    assert m.regs[7] == 0x7F01


def test_sub_word_stores_touch_only_their_bytes():
    b = (Builder().li("x5", DATA).li("x6", 0x1122_3344).op("sw", rs1="x5", rs2="x6")
         .li("x6", 0xFFFF_FFAB).op("sb", rs1="x5", rs2="x6", imm=1)
         .li("x6", 0x1234_BEEF).op("sh", rs1="x5", rs2="x6", imm=2)
         .op("lw", "x7", "x5").exit("zero"))
    m, _ = execute(b)
    assert m.regs[7] == 0xBEEF_AB44


def test_negative_offsets_and_word_at_end_of_ram():
    m, _ = execute(Builder().li("x5", RAM_BASE + 0x40000).li("x6", 0xCAFE_F00D)
                   .op("sw", rs1="x5", rs2="x6", imm=-4).op("lw", "x7", "x5", imm=-4).exit("zero"))
    assert m.regs[7] == 0xCAFE_F00D
    assert m.ram[-4:] == bytes.fromhex("0df0feca")


@pytest.mark.parametrize("load", ["lb", "lbu", "lh", "lhu", "lw"])
def test_halfwords_and_bytes_at_the_end_of_ram_and_past_it(load):
    size = {"lb": 1, "lbu": 1, "lh": 2, "lhu": 2, "lw": 4}[load]
    end = RAM_BASE + 0x40000
    _m, outcome = execute(Builder().li("x5", end - size).op(load, "x6", "x5").exit("zero"))
    assert outcome.reason == "exit"                       # the last one in RAM loads
    _m, outcome = execute(Builder().li("x5", end).op(load, "x6", "x5").exit("zero"))
    assert (outcome.reason, outcome.addr) == ("bus-error", end)    # the next is outside


def _branch(op, a, b):
    """Exit code 1 when ``op x5, x6`` is taken, 2 when not."""
    prog = (Builder().li("x5", a).li("x6", b).op("addi", "a0", imm=1)
            .op(op, rs1="x5", rs2="x6", target="taken").op("addi", "a0", imm=2)
            .label("taken").exit())
    return execute(prog)[1].code


BRANCH_VECTORS = [
    ("beq", 7, 7, True), ("beq", 7, 8, False),
    ("bne", 7, 8, True), ("bne", 7, 7, False),
    ("blt", 0xFFFF_FFFF, 1, True), ("blt", 1, 0xFFFF_FFFF, False), ("blt", 3, 3, False),
    ("bge", 3, 3, True), ("bge", 0xFFFF_FFFF, 1, False), ("bge", 0x7FFF_FFFF, 0x8000_0000, True),
    ("bltu", 1, 0xFFFF_FFFF, True), ("bltu", 0xFFFF_FFFF, 1, False), ("bltu", 4, 4, False),
    ("bgeu", 0xFFFF_FFFF, 1, True), ("bgeu", 1, 0xFFFF_FFFF, False), ("bgeu", 4, 4, True),
]


@pytest.mark.parametrize("op, a, b, taken", BRANCH_VECTORS)
def test_branches(op, a, b, taken):
    assert _branch(op, a, b) == (1 if taken else 2)


@pytest.mark.parametrize("op, a, b, taken", BRANCH_VECTORS)
def test_branches_to_a_misaligned_target_halt_exactly_when_taken(op, a, b, taken):
    # This path uses the generic condition, the aligned path an inlined copy: same vectors.
    prog = Builder().li("x5", a).li("x6", b).op(op, rs1="x5", rs2="x6", imm=6).exit("zero")
    outcome = execute(prog)[1]
    assert outcome.reason == ("misaligned-fetch" if taken else "exit")


def test_backward_branch_loops():
    prog = (Builder().li("x5", 10).li("a0", 0).label("loop").op("addi", "a0", "a0", imm=3)
            .op("addi", "x5", "x5", imm=-1).op("bne", rs1="x5", rs2="zero", target="loop").exit())
    assert execute(prog)[1].code == 30


def test_jal_links_and_jumps():
    b = Builder().op("jal", "ra", target="f").op("addi", "a0", "a0", imm=100).exit()
    b.label("f").op("addi", "a0", imm=5).op("jalr", "zero", "ra", imm=0)
    m, outcome = execute(b)
    assert outcome.code == 105
    assert m.regs[1] == RAM_BASE + 4


def test_jalr_clears_bit_0_and_reads_rs1_before_writing_rd():
    # x5 = address of "target" + 1; jalr x5, 0(x5): lands on target, x5 = return address.
    b = Builder().op("auipc", "x5", imm=0).op("addi", "x5", "x5", imm=16 + 1)
    b.op("jalr", "x5", "x5", imm=0)               # at RAM_BASE + 8
    b.op("addi", "a0", imm=1).label("target").exit("zero")  # skipped addi at +12, target +16
    m, outcome = execute(b)
    assert outcome.reason == "exit"
    assert m.regs[5] == RAM_BASE + 12
    assert m.regs[10] == 0


def test_jalr_negative_offset():
    b = Builder().op("jal", "zero", target="start").label("f").op("addi", "a0", imm=9).exit()
    b.label("start").op("auipc", "x6", imm=0).op("jalr", "ra", "x6", imm=-12)  # f = auipc - 12
    assert execute(b)[1].code == 9


@pytest.mark.parametrize("build, target", [
    (lambda b: b.op("jal", "ra", imm=6), RAM_BASE + 6),
    (lambda b: b.op("beq", rs1="zero", rs2="zero", imm=-2), RAM_BASE - 2),
    (lambda b: b.li("x5", RAM_BASE + 0x102).op("jalr", "ra", "x5", imm=0), RAM_BASE + 0x102),
    (lambda b: b.li("x5", RAM_BASE + 0x100).op("jalr", "ra", "x5", imm=3), RAM_BASE + 0x102),
])
def test_misaligned_jump_and_branch_targets_halt_on_the_jump(build, target):
    b = build(Builder())
    jump_pc = b.pc - 4
    m, outcome = execute(b.exit("zero"))
    assert outcome.reason == "misaligned-fetch"
    assert (outcome.pc, outcome.addr) == (jump_pc, target)
    assert outcome.instret == (jump_pc - RAM_BASE) // 4  # everything before the jump retired
    assert m.regs[1] == 0  # the link register is not written


def test_untaken_branch_to_misaligned_target_is_harmless():
    prog = (Builder().li("x5", 1).op("beq", rs1="x5", rs2="zero", imm=6)
            .op("addi", "a0", imm=4).exit())
    assert execute(prog)[1].code == 4


def test_fence_is_a_no_op():
    prog = Builder().op("addi", "a0", imm=3).op("fence", imm=0xFF).exit()
    _m, outcome = execute(prog)
    assert (outcome.reason, outcome.code, outcome.instret) == ("exit", 3, 3)
