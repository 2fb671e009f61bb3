"""Assembler diagnostics through the CLI: exact ``file:line:col: error:`` lines, exit 1."""
import subprocess
import sys

import pytest

from spikekal.commands.cli import main


def run_asm(tmp_path, capsys, text, *extra):
    src = tmp_path / "t.s"
    src.write_text(text)
    status = main(["asm", str(src), "-o", str(tmp_path / "t.elf"), *extra])
    err = capsys.readouterr().err.replace(str(src), "t.s")
    return status, err.splitlines()


@pytest.mark.parametrize("text, expected", [
    ("  addd a0, a1, a2", "t.s:1:3: error: unknown instruction 'addd' (did you mean 'add'?)"),
    ("nop\n  add a0, a1",
     "t.s:2:3: error: wrong number of operands for 'add': got 2, expected add rd, rs1, imm; "
     "add rd, rs1, rs2"),
    ("addi a0, a0, a1",
     "t.s:1:14: error: operand 3 of 'addi' should be an immediate or symbol (imm), found 'a1'"),
    ("lw a0, a1",
     "t.s:1:8: error: operand 2 of 'lw' should be an address 'offset(register)' (mem), "
     "found 'a1'"),
    ("addi a0, a0, 5000", "t.s:1:14: error: immediate 5000 out of range -2048..2047"),
    ("sw a0, -2049(a1)", "t.s:1:8: error: offset -2049 out of range -2048..2047"),
    ("slli a0, a0, 32", "t.s:1:14: error: shift amount 32 out of range 0..31"),
    ("lui a0, 0x100000", "t.s:1:9: error: upper immediate 1048576 out of range 0..1048575"),
    ("csrrwi a0, cycle, 32", "t.s:1:19: error: immediate 32 out of range 0..31"),
    ("j nowhere", "t.s:1:3: error: undefined symbol 'nowhere'"),
    ("j 1f", "t.s:1:3: error: undefined local label '1f' (no '1:' after this line)"),
    ("j 1b", "t.s:1:3: error: undefined local label 1b (no '1:' before this line)"),
    ("x: nop\n  x: nop", "t.s:2:3: error: duplicate label 'x' (first defined at t.s:1)"),
    (".wrod 1", "t.s:1:1: error: unknown directive '.wrod' (did you mean '.word'?)"),
    ('.ascii "abc', "t.s:1:8: error: unterminated string"),
    ("beq a0, a1, .+3", "t.s:1:13: error: branch offset 3 is misaligned: target must be a "
                        "multiple of 2 bytes from the instruction"),
    ("beq a0, a1, far\n.data\n.zero 4096\nfar:",  # another section: not relaxed (as GNU)
     "t.s:1:13: error: branch offset 4100 out of range -4096..4094"),
    ("jal far\n.zero 0x100000\nfar:",
     "t.s:1:5: error: jump offset 1048580 out of range -1048576..1048574"),
    ("csrr a0, bogus", "t.s:1:10: error: unknown CSR 'bogus' (known names: mcycle, minstret, "
                       "mcycleh, minstreth, cycle, instret, cycleh, instreth; or give a number)"),
    (".byte 256", "t.s:1:7: error: value 256 does not fit in 1 byte(s): range -128..255"),
    ("li a0, x\n.equ x, 1", "t.s:1:8: error: li needs a constant defined before this line "
                            "(use la for addresses)"),
    (".bss\nnop", "t.s:2:1: error: instructions cannot go in bss section .bss"),
    (".option pic", "t.s:1:9: error: .option pic is not supported: code is always "
                    "position-dependent (la is auipc+addi)"),
    (".insn r 0x0c, 0, 0, a0, a1, a2", "t.s:1:9: error: opcode 0xc must be in 0..0x7f with the "
                                       "low two bits 11 (a 32-bit instruction)"),
    (".word 1 / 0", "t.s:1:9: error: division by zero"),
    (".section .sdata\n", "t.s:1:10: error: section .sdata would not be loaded: give it the "
                          "'a' flag (e.g. .section .sdata, \"aw\") or use .text, .data, .bss, "
                          ".rodata or their .NAME.* forms"),
    (".rept 2\nnop\n", "t.s:1:1: error: .rept without a matching .endr"),
    ("nop\n.endr", "t.s:2:1: error: .endr without a matching .rept"),
    ("x: .rept 2", "t.s:1:4: error: .rept must start its line (no label before it)"),
    (".popsection", "t.s:1:1: error: .popsection without a matching .pushsection"),
    ("nop\nnop\n.org 4", "t.s:3:6: error: .org 0x4 would move backwards (the section is "
                        "already 0x8 bytes)"),
    (".if 1\nnop", "t.s:1:1: error: .if without a matching .endif"),
    (".else", "t.s:1:1: error: .else without a matching .if"),
    (".if 1\n.else\n.else\n.endif", "t.s:3:1: error: .else after .else"),
    (".if x\n.endif", "t.s:1:5: error: 'x' must be defined before this line (a constant is "
                     "needed here)"),
    (".macro M\nnop", "t.s:1:1: error: .macro without a matching .endm"),
    (".endm", "t.s:1:1: error: .endm without a matching .macro"),
    (".macro M a\n.endm\nM 1, 2", "t.s:3:6: error: macro M takes at most 1 argument(s)"),
    (".macro M a:req\n.endm\nM", "t.s:3:1: error: macro M: missing value for required "
                                "parameter a"),
    (".macro M a\n addi a0, a0, \\a\n.endm\nnop\n  M 5000",
     "t.s:2:15: error: immediate 5000 out of range -2048..2047 (in macro M used at t.s:5)"),
    (".macro M\n M\n.endm\nM", "t.s:2:2: error: macro M nested more than 100 deep (in macro "
                              "M used at t.s:2, 99 levels) (in macro M used at t.s:4)"),
    (".bss\n.word 0, 1", "t.s:2:10: error: bss section .bss can hold only zeros"),
    ("addi a0, a0, (1", "t.s:1:16: error: expected ')'"),
])
def test_each_error_kind(tmp_path, capsys, text, expected):
    status, lines = run_asm(tmp_path, capsys, text, "--ram-size", "2M")
    assert status == 1
    assert lines == [expected]
    assert not (tmp_path / "t.elf").exists()


def test_all_errors_in_a_file_are_reported_in_order(tmp_path, capsys):
    text = "addd a0, a0, a0\nnop\nj missing\naddi a0, a0, 4096\n.bogus\nx:\nx:\n"
    status, lines = run_asm(tmp_path, capsys, text)
    assert status == 1
    assert [line.split(": error:")[0] for line in lines] == [
        "t.s:1:1", "t.s:3:3", "t.s:4:14", "t.s:5:1", "t.s:7:1"]


def test_errors_in_several_files(tmp_path, capsys):
    (tmp_path / "a.s").write_text("nop\nfoo\n")
    (tmp_path / "b.s").write_text("j bar\n")
    status = main(["asm", str(tmp_path / "a.s"), str(tmp_path / "b.s"), "-o",
                   str(tmp_path / "out.elf")])
    err = capsys.readouterr().err.replace(str(tmp_path) + "/", "")
    assert status == 1
    assert err.splitlines() == ["a.s:2:1: error: unknown instruction 'foo'",
                                "b.s:1:3: error: undefined symbol 'bar'"]


def test_no_traceback_from_the_real_command(tmp_path):
    src = tmp_path / "t.s"
    src.write_text("addi a0, a0, 99999\n")
    proc = subprocess.run([sys.executable, "-m", "spikekal", "asm", str(src), "-o",
                           str(tmp_path / "t.elf")], capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stderr == f"{src}:1:14: error: immediate 99999 out of range -2048..2047\n"


def test_refuses_to_overwrite_an_input(tmp_path, capsys):
    src = tmp_path / "t.s"
    src.write_text("nop\n")
    assert main(["asm", str(src), "-o", str(src)]) == 2
    assert capsys.readouterr().err == (f"spikekal asm: error: -o {src}: is the same file as the "
                                       f"input {src}; refusing to overwrite it\n")
    assert src.read_text() == "nop\n"
    assert main(["asm", str(src), "--bin", str(src)]) == 2


def test_needs_an_output(tmp_path, capsys):
    src = tmp_path / "t.s"
    src.write_text("nop\n")
    assert main(["asm", str(src)]) == 2
    assert "no output requested" in capsys.readouterr().err


def test_program_too_big_for_ram_stops_at_the_statement(tmp_path, capsys):
    status, lines = run_asm(tmp_path, capsys, "nop\n.zero 2048\nnop\n", "--ram-size", "1K")
    assert status == 1
    assert lines == ["t.s:2:1: error: section .text takes the program to 2052 bytes, past the "
                     "1024 bytes from 0x80000000 to the end of the 1024-byte RAM; assembly "
                     "stopped"]


def test_program_pushed_out_of_ram_by_alignment_is_a_link_error(tmp_path, capsys):
    # 1020 + 4 bytes fit; the link step aligns .data to 16, so it ends at 0x80000404
    text = ".zero 1020\n.data\n.balign 16\n.word 1\n"
    status, lines = run_asm(tmp_path, capsys, text, "--ram-size", "1K")
    assert status == 1
    assert lines == ["spikekal asm: error: program occupies 0x80000000..0x80000404, outside RAM "
                     "0x80000000..0x80000400 (1 KiB)"]


def test_warning_does_not_fail(tmp_path, capsys):
    status, lines = run_asm(tmp_path, capsys, ".option rvc\nnop\n")
    assert status == 0
    assert lines == ["t.s:1:9: warning: .option rvc has no effect: only RV32IM is assembled, "
                     "compressed instructions are never emitted"]


def test_unreadable_source_is_a_user_error(tmp_path, capsys):
    assert main(["asm", str(tmp_path / "missing.s"), "-o", str(tmp_path / "o.elf")]) == 2
    assert "cannot read" in capsys.readouterr().err
