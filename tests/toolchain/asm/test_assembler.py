"""Assembler behaviour against hand-encoded words (RISC-V unprivileged spec, ch. 2 and 34)."""
import pytest

from spikekal.toolchain.asm import AsmError, assemble
from spikekal.isa.encoding import fields
from spikekal.isa.table import INSTRUCTIONS, decode
from tests.support.paths import FIRMWARE

BASE = 0x8000_0000


def program(src: str, **kw):
    return assemble([("t.s", src)], **kw)


def section(src: str, name: str = ".text") -> bytes:
    return next(s for s in program(src).sections if s.name == name).data


def words(src: str) -> list[int]:
    data = section(src)
    return [int.from_bytes(data[i:i + 4], "little") for i in range(0, len(data), 4)]


# Words worked out by hand from the spec's field layouts.
@pytest.mark.parametrize("line, word", [
    ("addi x1, x2, 3", 0x00310093),          # I: imm | rs1 | f3 | rd | OP-IMM
    ("addi ra, sp, -1", 0xFFF10093),
    ("add x3, x1, x2", 0x002081B3),          # R
    ("sub gp, ra, sp", 0x402081B3),
    ("slli x1, x2, 5", 0x00511093),          # I shift, imm[11:5] = 0
    ("srai x1, x2, 5", 0x40515093),          # imm[11:5] = 0100000
    ("lw x5, 8(x6)", 0x00832283),            # load
    ("lw t0, (t1)", 0x00032283),
    ("sw x5, 12(x6)", 0x00532623),           # S: imm split 11:5 / 4:0
    ("sw t0, -1(t1)", 0xFE532FA3),
    ("lui x5, 0x12345", 0x123452B7),         # U
    ("auipc t0, 1", 0x00001297),
    ("mul x1, x2, x3", 0x023100B3),          # M
    ("remu a0, a1, a2", 0x02C5F533),
    ("csrrs t0, cycle, x0", 0xC00022F3),     # Zicsr
    ("csrrwi a0, mcycle, 5", 0xB002D573),
    ("ecall", 0x00000073),
    ("ebreak", 0x00100073),
    ("fence", 0x0FF0000F),
    ("fence rw, w", 0x0310000F),
    ("jalr ra, 4(a0)", 0x004500E7),
    ("jalr a0, a1, 12", 0x00C58567),
    ("add s0, fp, x8", 0x00840433),          # fp is s0 = x8
])
def test_formats_hand_encoded(line, word):
    assert words(line) == [word]


def test_branch_and_jump_offsets():
    # beq +16: imm[4:1] = 8 in bits 11:8; jal +2048: imm[11] in bit 20; backwards jal -4.
    assert words("beq x1, x2, .+16") == [0x00208863]
    assert words("jal x1, .+2048") == [0x001000EF]
    assert words("nop\nj .-4") == [0x00000013, 0xFFDFF06F]
    assert words("1: beq x0, x0, 1b") == [0x00000063]


@pytest.mark.parametrize("value, expected", [   # GNU as 2.40 -march=rv32im expansions
    (0, [0x00000513]), (2047, [0x7FF00513]), (-2048, [0x80000513]),
    (2048, [0x00001537, 0x80050513]), (0x12345000, [0x12345537]),
    (0x12345678, [0x12345537, 0x67850513]), (0xFFFFF800, [0x80000513]),
    (0x7FFFF800, [0x80000537, 0x80050513]), (0x80000000, [0x80000537]),
    (0xFFFFFFFF, [0xFFF00513]), (-1, [0xFFF00513]), (0x7FFFFFFF, [0x80000537, 0xFFF50513]),
])
def test_li_matches_gnu_expansion(value, expected):
    assert words(f"li a0, {value}") == expected


def test_li_refuses_values_beyond_32_bits():
    with pytest.raises(AsmError, match=r"t.s:1:8: error: li value 4294967296 out of range"):
        program("li a0, 0x100000000")


@pytest.mark.parametrize("line, expected", [
    ("nop", [0x00000013]), ("mv a0, a1", [0x00058513]), ("not a0, a1", [0xFFF5C513]),
    ("neg a0, a1", [0x40B00533]), ("seqz a0, a1", [0x0015B513]), ("snez a0, a1", [0x00B03533]),
    ("sltz a0, a1", [0x0005A533]), ("sgtz a0, a1", [0x00B02533]), ("ret", [0x00008067]),
    ("jr a0", [0x00050067]), ("jalr a0", [0x000500E7]), ("jalr a1, 4", [0x004580E7]),
    ("jr 4(a1)", [0x00458067]), ("jalr a0, a1", [0x00058567]),
    ("csrr a0, cycle", [0xC0002573]), ("csrw mcycle, a0", [0xB0051073]),
    ("csrw mcycle, 3", [0xB001D073]), ("csrs cycle, a0", [0xC0052073]),
    ("csrc cycle, a0", [0xC0053073]), ("csrwi mcycle, 3", [0xB001D073]),
    ("csrsi mcycle, 1", [0xB000E073]), ("csrci mcycle, 1", [0xB000F073]),
    ("rdcycle a0", [0xC0002573]), ("rdcycleh a0", [0xC8002573]),
    ("rdinstret a0", [0xC0202573]), ("rdinstreth a0", [0xC8202573]),
    ("csrr a0, 0xc01", [0xC0102573]), ("add a0, a1, 5", [0x00558513]),
    ("sll a0, a1, 3", [0x00359513]), ("sgt a0, a1, a2", [0x00B62533]),
    ("sgtu a0, a1, a2", [0x00B63533]), ("move a0, a1", [0x00058513]), ("scall", [0x73]),
    ("sbreak", [0x00100073]), ("zext.b a0, a1", [0x0FF5F513]), ("unimp", [0xC0001073]),
])
def test_pseudo_instruction_expansions(line, expected):
    assert words(line) == expected


def test_branch_pseudos_swap_or_use_zero():
    # offsets 0 (to the statement itself): only the register fields differ
    cases = {"beqz a0, .": "beq a0, x0, .", "bnez a0, .": "bne a0, x0, .",
             "blez a0, .": "bge x0, a0, .", "bgez a0, .": "bge a0, x0, .",
             "bltz a0, .": "blt a0, x0, .", "bgtz a0, .": "blt x0, a0, .",
             "bgt a0, a1, .": "blt a1, a0, .", "ble a0, a1, .": "bge a1, a0, .",
             "bgtu a0, a1, .": "bltu a1, a0, .", "bleu a0, a1, .": "bgeu a1, a0, ."}
    for pseudo, real in cases.items():
        assert words(pseudo) == words(real), pseudo


def test_la_call_tail_are_pc_relative_pairs():
    # target at +0x1008 from the auipc: hi = (0x1008 + 0x800) >> 12 = 1, lo = 8
    assert words("la a0, x\n.zero 4096\nx:")[:2] == [0x00001517, 0x00850513]
    # +0x1800: hi = 2, lo = -2048
    assert words("la a0, x\n.zero 0x17f8\nx:")[:2] == [0x00002517, 0x80050513]
    assert words("call f\nf: nop") == [0x00000097, 0x008080E7, 0x13]
    assert words("tail f\nf: nop") == [0x00000317, 0x00830067, 0x13]
    assert words("call a0, f\nf:") == [0x00000317, 0x00830567]  # GNU uses t1 here too
    assert words("jump f, t0\nf:") == [0x00000297, 0x00828067]
    assert words("lw a0, x\nx: .word 7") == [0x00000517, 0x00852503, 7]
    assert words("sw a0, x, t0\nx:") == [0x00000297, 0x00A2A423]


def test_hi_lo_and_pcrel_relocations():
    src = """
        lui a0, %hi(x)
        addi a0, a0, %lo(x)
    1:  auipc a1, %pcrel_hi(x)
        addi a1, a1, %pcrel_lo(1b)
        .zero 0x7f0
    x:
    """
    w = words(src)
    # x = 0x80000800: %hi = 0x80001 (rounded up), %lo = -2048
    assert w[:2] == [0x80001537, 0x80050513]
    # x - 0x80000008 = 0x7f8: hi = (0x7f8 + 0x800) >> 12 = 0, lo = 2040
    assert w[2:4] == [0x00000597, 0x7F858593]


@pytest.mark.parametrize("text, value", [     # GNU as precedence and 64-bit semantics
    ("1 + 2 << 3", 17), ("1 | 2 + 3", 6), ("-7 / 2", -3), ("-7 % 2", -1), ("1 == 1", -1),
    ("1 < 2", -1), ("2 && 3", 1), ("0 || 0", 0), ("!5", 0), ("5 ! 1", -1), ("~0 & 0xff", 255),
    ("'a'", 97), ("'\\n", 10), ("010", 8), ("0b101", 5), ("0x10 * (3 - 1)", 32),
    ("e - s", 8), (". - s", 16), ("-8 >> 61", 7),
])
def test_expressions(text, value):
    data = section(f".data\ns: .word 1, 2\ne: .word 0, 0\n.word {text}", ".data")
    assert int.from_bytes(data[16:20], "little") == value & 0xFFFFFFFF


def test_numeric_local_labels():
    # '1: j 1b' on one line: the label is defined first, so 1b is the jump itself
    w = words("1: j 1f\n1: j 1b\n2: j 1b\n1: j 2b")
    assert w == [0x0040006F, 0x0000006F, 0xFFDFF06F, 0xFFDFF06F]


def test_semicolons_comments_and_block_comments():
    src = "nop; nop # ; nop\n/* nop\n nop */ addi a0, a0, 1 /* x */ ; ret"
    assert words(src) == [0x13, 0x13, 0x00150513, 0x00008067]


def test_data_directives_layout():
    src = """.data
    .byte 1, -1, 255
    .half 0x1234
    .short -2
    .word 0xdeadbeef
    .ascii "ab\\n\\x41\\101"
    .asciz "z"
    .string ""
    .align 2
    .zero 3
    .space 2, 0x55
    .balign 8
    .dword -1
    """
    data = section(src, ".data")
    assert data == (b"\x01\xff\xff" + b"\x34\x12" + b"\xfe\xff" + b"\xef\xbe\xad\xde"
                    + b"ab\nAA" + b"z\0" + b"\0" + b"\0" * 1 + b"\0" * 3 + b"\x55\x55"
                    + b"\0" * 7 + b"\xff" * 8)


def test_code_alignment_follows_gnu():
    # .byte then .align 3 pads 0x00, c.nop, nop; .p2align 2 in code is only recorded
    # (GNU skips code alignment at or below 4 bytes); the section end is padded to its
    # alignment with the same filler.
    data = section("nop\n.byte 1\n.align 3\nnop\n.half 3\n.p2align 2\nnop\n.byte 2\n")
    assert data.hex() == ("13000000" "01" "00" "0100" "13000000" "0300" "13000000" "02"
                          "00" "13000000")
    # skipped (12 > 4 bytes) but recorded: the section still ends on 16 bytes
    assert section("nop\n.balign 16, , 4\nnop") == bytes.fromhex("13000000" * 4)
    assert section(".byte 1\n.align 2, 0\nnop") == bytes.fromhex("01000000" "13000000")


def test_equ_set_and_assignment():
    w = words(".equ A, 5\n.set B, A * 2\nC = B + 1\naddi a0, a0, C\n.set B, 1\n"
              "addi a0, a0, B\naddi a0, a0, D\n.equ D, 7")
    assert w == [0x00B50513, 0x00150513, 0x00750513]


def test_sections_placement_symbols_and_entry():
    src = """
        .section .rodata
    msg: .asciz "hi"
        .data
        .align 3
    val: .word msg
        .bss
    buf: .zero 16
        .text
        .globl _start
        .type _start, @function
    helper: ret
    _start: la a0, val
        .size _start, . - _start
    """
    p = program(src)
    layout = [(s.name, s.kind, s.addr, s.size) for s in p.sections]
    assert layout == [(".text", "text", BASE, 12), (".rodata", "data", BASE + 12, 3),
                      (".data", "data", BASE + 16, 4), (".bss", "bss", BASE + 20, 16)]
    syms = {s.name: s for s in p.symbols}
    assert (syms["_start"].value, syms["_start"].binding, syms["_start"].kind,
            syms["_start"].size) == (BASE + 4, "global", "func", 8)
    assert (syms["helper"].binding, syms["buf"].section_name) == ("local", ".bss")
    assert p.entry == BASE + 4
    data = next(s for s in p.sections if s.name == ".data").data
    assert int.from_bytes(data, "little") == BASE + 12


def test_entry_defaults_to_text_start_and_text_base_option():
    p = assemble([("t.s", "nop")], text_base=0x8000_1000)
    assert p.entry == 0x8000_1000 and p.sections[0].addr == 0x8000_1000


def test_multiple_files_share_globals_only():
    a = ".globl f\nf: ret\nlocal: nop"
    b = ".globl _start\n_start: call f\nlocal: j local"
    p = assemble([("a.s", a), ("b.s", b)])
    text = p.sections[0].data
    # b's text follows a's 8 bytes: call f from 0x80000008 back to 0x80000000 (delta -8)
    assert text[8:16] == bytes.fromhex("97000000" "e78080ff")
    assert p.entry == BASE + 8
    with pytest.raises(AsmError, match="undefined symbol 'local2'"):
        assemble([("a.s", "local2: nop"), ("b.s", "j local2")])


def test_linker_symbols_of_link_ld():
    p = program("la sp, __stack_top\nla a0, __bss_start\n.bss\n.zero 8")
    w = [int.from_bytes(p.sections[0].data[i:i + 4], "little") for i in (0, 4, 8, 12)]
    assert w[0] == 0x00040117  # auipc sp, 0x40: 0x80040000 - 0x80000000
    assert w[3] == 0x00850513  # addi a0, a0, 8: bss at +0x10, 8 bytes after the auipc


def test_insn_forms():
    assert words(".insn r CUSTOM_0, 1, 2, a0, a1, a2") == [0x04C5950B]
    assert words(".insn r 0x0b, 1, 2, a0, a1, a2") == [0x04C5950B]
    assert words(".insn i 0x0b, 1, a0, a1, 4") == [0x0045950B]
    assert words(".insn i LOAD, 2, a0, 4(a1)") == [0x0045A503]   # lw a0, 4(a1)
    assert words(".insn s STORE, 2, a0, 4(a1)") == [0x00A5A223]  # sw a0, 4(a1)
    assert words(".insn b BRANCH, 0, a0, a1, .") == [0x00B50063]
    assert words(".insn u LUI, a0, 0x12345") == [0x12345537]
    assert words(".insn j JAL, ra, .+8") == [0x008000EF]
    assert words(".insn 0x00000013") == [0x13]


def _operand_text(kind: str) -> str:
    return {"rd": "a0", "rs1": "a1", "rs2": "a2", "imm": "-5", "shamt": "7", "mem": "-8(a1)",
            "btarget": ".+12", "jtarget": ".-16", "uimm": "0x54321", "csr": "mcycle",
            "zimm": "9", "pred": "rw", "succ": "io"}[kind]


@pytest.mark.parametrize("instr", INSTRUCTIONS, ids=lambda i: i.name)
def test_every_table_row_assembles_and_decodes(instr):
    """Each row (NFU rows included) by its own operand list: decode gives the row back and
    the fields carry the operand values."""
    line = f"{instr.name} {', '.join(_operand_text(k) for k in instr.operands)}"
    (word,) = words(line)
    assert decode(word) is instr
    f = fields(word)
    expect = {"rd": ("rd", 10), "rs1": ("rs1", 11), "rs2": ("rs2", 12)}
    for kind in instr.operands:
        if kind in expect:
            name, value = expect[kind]
            assert f[name] == value, line
    imm = {"I": f["imm_i"], "S": f["imm_s"], "B": f["imm_b"], "U": f["imm_u"],
           "J": f["imm_j"]}.get(instr.fmt)
    wanted = {"imm": -5, "mem": -8, "btarget": 12, "jtarget": -16, "uimm": 0x54321,
              "csr": 0xB00 - 4096}
    for kind in instr.operands:
        if kind in wanted:
            assert imm == wanted[kind], line


def test_listing_hex_and_stdin_through_cli(tmp_path, capsys, monkeypatch):
    import io

    from spikekal.commands.cli import main

    source = "start: li a0, 0x12345678\n.byte 1, 2\n.bss\nbuf: .zero 8\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(source))
    hex_path = tmp_path / "p.hex"
    assert main(["asm", "-", "--listing", "-", "--hex", str(hex_path)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "80000000  12345537     <stdin>:1        start: li a0, 0x12345678",
        "80000004  67850513",
        "80000008  01 02        <stdin>:2        .byte 1, 2",
        "8000000a               <stdin>:3        .bss",
        "8000000c  <8 bytes>    <stdin>:4        buf: .zero 8",
    ]
    # the text ends padded to 4 bytes with GNU's c.nop filler (0x0001)
    assert hex_path.read_text().split() == ["@00000000", "12345537", "67850513", "00010201"]


def test_option_stack_local_binding_and_warnings():
    p = program(".option push\n.option norelax\n.option pop\n.globl a, b\n.local b\n"
                "a: nop\nb: nop\n.equ K, 3\n")
    binding = {s.name: (s.binding, s.section_name) for s in p.symbols}
    assert binding == {"a": ("global", ".text"), "b": ("local", ".text"), "K": ("local", None)}
    assert p.warnings == []
    with pytest.raises(AsmError, match=r"t\.s:1:9: error: \.option pop without a matching"):
        program(".option pop")


def test_forward_equ_of_a_label_stays_in_its_section():
    p = program(".equ x, start + 4\n.equ k, 2 * 3\nstart: nop\nnop\n.word x, k")
    syms = {s.name: (s.value, s.section_name) for s in p.symbols}
    assert syms["x"] == (BASE + 4, ".text") and syms["k"] == (6, None)
    assert words(".equ x, start + 4\nstart: nop\n.word x")[1] == BASE + 4


def test_link_step_defines_what_link_ld_defines():
    """The link step's provided symbols and section order are those of
    firmware/spikekal/firmware/link.ld."""
    import re

    from spikekal.toolchain.asm.link import linker_symbols

    script = (FIRMWARE
              / "link.ld").read_text()
    defined = set(re.findall(r"^\s*(\w+)\s*=", script, re.M))
    assert set(linker_symbols([], 256 * 1024)) == defined
    outputs = re.findall(r"^\s*(\.\w+)\s*(?:\(NOLOAD\))?\s*:", script, re.M)
    p = program(".bss\n.byte 0\n.data\n.byte 1\n.section .rodata\n.byte 2\n.text\nnop")
    assert [s.name for s in p.sections] == outputs
    assert "KEEP(*(.text.start))" in script.split(".rodata")[0]
