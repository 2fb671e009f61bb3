"""Disassembler: hand-encoded words (RISC-V spec field layouts) in both styles, every
table row printable, NFU rows by name, the CLI and its refusals."""
import subprocess

import pytest

from spikekal.commands.cli import main
from spikekal.toolchain.disasm import disassemble_file, disassemble_word
from spikekal.toolchain.elf import Section, Symbol, write_elf
from spikekal.isa.encoding import encode
from spikekal.isa.table import INSTRUCTIONS, decode

PC = 0x8000_0000
SYMS = [Symbol("_start", PC, 0, ".text", "global", "func"),
        Symbol("loop", PC + 0x10, 0, ".text", "local", "notype")]

# (word, default style, no-aliases style); words hand-assembled from the spec's formats.
VECTORS = [
    (0x00000013, "nop", "addi\tzero,zero,0"),
    (0x00500513, "li\ta0,5", "addi\ta0,zero,5"),
    (0x00058513, "mv\ta0,a1", "addi\ta0,a1,0"),
    (0xFFF58513, "add\ta0,a1,-1", "addi\ta0,a1,-1"),
    (0xFFF5C513, "not\ta0,a1", "xori\ta0,a1,-1"),
    (0x40C00533, "neg\ta0,a2", "sub\ta0,zero,a2"),
    (0x0015B513, "seqz\ta0,a1", "sltiu\ta0,a1,1"),
    (0x00B03533, "snez\ta0,a1", "sltu\ta0,zero,a1"),
    (0x0005A533, "sltz\ta0,a1", "slt\ta0,a1,zero"),
    (0x00B02533, "sgtz\ta0,a1", "slt\ta0,zero,a1"),
    (0x01F59513, "sll\ta0,a1,0x1f", "slli\ta0,a1,0x1f"),
    (0x4035D513, "sra\ta0,a1,0x3", "srai\ta0,a1,0x3"),
    (0x12345537, "lui\ta0,0x12345", "lui\ta0,0x12345"),
    (0x00008067, "ret", "jalr\tzero,0(ra)"),
    (0x00028067, "jr\tt0", "jalr\tzero,0(t0)"),
    (0x00428367, "jalr\tt1,4(t0)", "jalr\tt1,4(t0)"),
    (0x000302E7, "jalr\tt0,t1", "jalr\tt0,0(t1)"),
    (0x0100006F, "j\t80000010 <loop>", "jal\tzero,80000010 <loop>"),
    (0x010000EF, "jal\t80000010 <loop>", "jal\tra,80000010 <loop>"),
    (0x00B50863, "beq\ta0,a1,80000010 <loop>", "beq\ta0,a1,80000010 <loop>"),
    (0x00050863, "beqz\ta0,80000010 <loop>", "beq\ta0,zero,80000010 <loop>"),
    (0x00A05863, "blez\ta0,80000010 <loop>", "bge\tzero,a0,80000010 <loop>"),
    (0x00A04863, "bgtz\ta0,80000010 <loop>", "blt\tzero,a0,80000010 <loop>"),
    # B-type +16, rs1 a0, rs2 a1: 0x00b50863 with funct3 (bits 14:12) of each branch; the
    # signed and unsigned pairs differ in funct3 bit 13 only (spec table 24.2)
    (0x00B51863, "bne\ta0,a1,80000010 <loop>", "bne\ta0,a1,80000010 <loop>"),
    (0x00B54863, "blt\ta0,a1,80000010 <loop>", "blt\ta0,a1,80000010 <loop>"),
    (0x00B55863, "bge\ta0,a1,80000010 <loop>", "bge\ta0,a1,80000010 <loop>"),
    (0x00B56863, "bltu\ta0,a1,80000010 <loop>", "bltu\ta0,a1,80000010 <loop>"),
    (0x00B57863, "bgeu\ta0,a1,80000010 <loop>", "bgeu\ta0,a1,80000010 <loop>"),
    (0x00A5F863, "bgeu\ta1,a0,80000010 <loop>", "bgeu\ta1,a0,80000010 <loop>"),
    (0x00055863, "bgez\ta0,80000010 <loop>", "bge\ta0,zero,80000010 <loop>"),
    (0x00054863, "bltz\ta0,80000010 <loop>", "blt\ta0,zero,80000010 <loop>"),
    (0x00051863, "bnez\ta0,80000010 <loop>", "bne\ta0,zero,80000010 <loop>"),
    (0xFFF10503, "lb\ta0,-1(sp)", "lb\ta0,-1(sp)"),
    (0xFEA11E23, "sh\ta0,-4(sp)", "sh\ta0,-4(sp)"),
    (0xC0002573, "rdcycle\ta0", "csrrs\ta0,cycle,zero"),
    (0xC8202573, "rdinstreth\ta0", "csrrs\ta0,instreth,zero"),
    (0xB0002573, "csrr\ta0,mcycle", "csrrs\ta0,mcycle,zero"),
    (0xB0059073, "csrw\tmcycle,a1", "csrrw\tzero,mcycle,a1"),
    (0xB002D573, "csrrw\ta0,mcycle,5", "csrrwi\ta0,mcycle,5"),
    (0x12302573, "csrr\ta0,0x123", "csrrs\ta0,0x123,zero"),
    (0x0FF0000F, "fence", "fence\tiorw,iorw"),
    (0x0310000F, "fence\trw,w", "fence\trw,w"),
    (0x02C5C533, "div\ta0,a1,a2", "div\ta0,a1,a2"),
    (0x00000073, "ecall", "ecall"),
    (0x00000000, ".4byte\t0x0", ".4byte\t0x0"),
    (0xFFFFFFFF, ".4byte\t0xffffffff", ".4byte\t0xffffffff"),
]


@pytest.mark.parametrize("word, default, canonical", VECTORS)
def test_hand_vectors(word, default, canonical):
    assert disassemble_word(word, PC, SYMS) == default
    assert disassemble_word(word, PC, SYMS, aliases=False) == canonical


def test_target_without_symbols_and_below_first_symbol():
    assert disassemble_word(0x0100006F, PC) == "j\t80000010"
    assert disassemble_word(0x0100006F, 0x100, SYMS) == "j\t110 <_start-0x7ffffef0>"


@pytest.mark.parametrize("instr", INSTRUCTIONS, ids=lambda i: i.name)
def test_every_row_prints_by_name(instr):
    word = encode(instr, rd=10, rs1=11, rs2=12, imm=8)
    assert decode(word) is instr
    text = disassemble_word(word, PC, aliases=False)
    assert text.split("\t")[0] == instr.name


@pytest.mark.parametrize("instr", [i for i in INSTRUCTIONS if i.unit == "nfu"],
                         ids=lambda i: i.name)
def test_nfu_rows_operands(instr):
    word = encode(instr, rd=5, rs1=6, rs2=7, imm=-3)
    expected = {"rd": "t0", "rs1": "t1", "rs2": "t2", "imm": "-3"}
    operands = ",".join(expected[k] for k in instr.operands)
    assert disassemble_word(word, PC) == f"{instr.name}\t{operands}"


def test_lui_addi_note_and_consumption():
    from spikekal.toolchain.disasm import Disassembler
    dis = Disassembler(SYMS)
    assert dis.text(0x80000537, PC) == "lui\ta0,0x80000"
    assert dis.text(0x01050513, PC + 4) == "add\ta0,a0,16 # 80000010 <loop>"
    assert dis.text(0x01050513, PC + 8) == "add\ta0,a0,16"  # the hi part was used up


def _elf(tmp_path):
    text = b"".join(w.to_bytes(4, "little") for w in (0x00500513, 0x0000006F))
    path = tmp_path / "p.elf"
    write_elf(path, PC, [Section(".text", PC, text, "text")],
              [Symbol("_start", PC, 8, ".text", "global", "func")])
    return path


def test_file_output_layout(tmp_path):
    path = _elf(tmp_path)
    assert disassemble_file(path) == (
        f"\n{path}:     file format elf32-littleriscv\n\n\nDisassembly of section .text:\n\n"
        "80000000 <_start>:\n"
        "80000000:\t00500513          \tli\ta0,5\n"
        "80000004:\t0000006f          \tj\t80000004 <_start+0x4>\n")


def test_matches_objdump_on_our_elf(binutils, tmp_path):
    objdump = binutils.objdump
    path = _elf(tmp_path)
    for flags, aliases in (([], True), (["-M", "no-aliases"], False)):
        gnu = subprocess.run([objdump, "-d", *flags, str(path)], capture_output=True, text=True,
                             check=True).stdout
        assert disassemble_file(path, aliases) == gnu


NOPS = bytes.fromhex("13000000") * 4
LAYOUTS = {  # sections starting without a symbol, and labels in a second section
    "symbol-later": ([Section(".text", PC, NOPS, "text")],
                     [Symbol("mid", PC + 8, 0, ".text", "global", "func")]),
    "no-symbols": ([Section(".text", PC, NOPS, "text")], []),
    "two-sections": ([Section(".text", PC, NOPS, "text"), Section(".text2", PC + 0x100, NOPS,
                                                                 "text")],
                     [Symbol("a", PC, 0, ".text", "global", "func"),
                      Symbol("b", PC + 0x104, 0, ".text2", "global", "func")]),
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_section_start_labels_match_objdump(binutils, tmp_path, layout):
    objdump = binutils.objdump
    sections, symbols = LAYOUTS[layout]
    path = tmp_path / "l.elf"
    write_elf(path, PC, sections, symbols)
    gnu = subprocess.run([objdump, "-d", str(path)], capture_output=True, text=True,
                         check=True).stdout
    assert disassemble_file(path) == gnu


def test_cli(tmp_path, capsys):
    path = _elf(tmp_path)
    assert main(["disasm", str(path), "-M", "no-aliases"]) == 0
    assert "addi\ta0,zero,5" in capsys.readouterr().out
    raw = tmp_path / "p.bin"
    raw.write_bytes((0x00500513).to_bytes(4, "little"))
    assert main(["disasm", "--raw", "--base", "0x1000", str(raw)]) == 0
    assert "    1000:\t00500513          \tli\ta0,5" in capsys.readouterr().out
    assert main(["disasm", str(raw)]) == 2
    assert "not an ELF file; pass --raw" in capsys.readouterr().err
    assert main(["disasm", "-M", "numeric", str(path)]) == 2
    assert "unknown option" in capsys.readouterr().err
    assert main(["disasm", str(tmp_path / "missing")]) == 2
    assert main(["disasm", "--raw", "--base", "zz", str(raw)]) == 2


def test_symbol_preference_at_one_address():
    from spikekal.toolchain.disasm import SymbolMap
    syms = [Symbol("__bss_start", PC, 0, ".bss", "global", "notype"),
            Symbol("values", PC, 256, ".bss", "local", "object"),
            Symbol("zz", PC + 8, 0, ".text", "local", "notype"),
            Symbol("aa", PC + 8, 0, ".text", "global", "notype"),
            Symbol("main", PC + 8, 0, ".text", "global", "func")]
    names = SymbolMap(syms, [".text", ".bss"])
    assert names.describe(PC + 4) == "80000004 <values+0x4>"  # objects before plain globals
    assert names.describe(PC + 8) == "80000008 <main>"  # functions first
    assert names.labels(".text") == {PC + 8: "main"}
