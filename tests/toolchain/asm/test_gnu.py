"""Our assembler against GNU as + ld (firmware/spikekal/firmware/link.ld) + objcopy, and GNU
tools reading our ELF.

The programs here target what GNU does in non-obvious ways: li expansions, code
alignment, expression precedence, section layout across files. The corpus-wide
cross-check is tests/toolchain/test_gnu_crosscheck.py (engineer E).
"""
import random
import subprocess
from collections.abc import Callable

import pytest

from spikekal.toolchain.asm import assemble
from spikekal.toolchain.asm.output import raw_binary
from spikekal.toolchain.elf import read_elf, write_elf
from tests.support.paths import FIRMWARE


def assert_same_as_gnu(binutils, sources, tmp_path):
    elf = binutils.link(sources, tmp_path, "gnu.elf")
    ours = assemble(sources)
    theirs = {s.name: (s.addr, s.size, s.kind) for s in read_elf(elf).sections if s.size}
    assert {s.name: (s.addr, s.size, s.kind) for s in ours.sections if s.size} == theirs
    expected = binutils.binary(elf)
    got = raw_binary(ours)
    first = next((i for i, (a, b) in enumerate(zip(expected, got, strict=False)) if a != b), None)
    assert got == expected, f"first difference at byte {first}, lengths {len(got)} / " \
                            f"{len(expected)}"
    return ours


PROGRAM = r"""
    .equ N, 5
    .section .text.start
    .globl _start
_start:
    la sp, __stack_top
    call main
    li a7, 93
    ecall
    .text
    .globl main
    .type main, @function
main:
    addi sp, sp, -16
    sw ra, 12(sp)
    la a0, table
    li a1, N
    mv a2, zero
1:  lw t0, 0(a0)
    add a2, a2, t0
    addi a0, a0, 4
    addi a1, a1, -1
    bnez a1, 1b
    beqz a2, 2f
    bgt a2, a1, 2f
    ble a2, a1, 2f
    bgtu a2, a1, 2f
    bleu a2, a1, 2f
    bltz a2, 2f
    bgez a2, 2f
    blez a2, 2f
    bgtz a2, 2f
2:  seqz t1, a2
    snez t1, a2
    sltz t1, a2
    sgtz t1, a2
    not t1, a2
    neg t1, a2
    lui t2, %hi(message)
    addi t2, t2, %lo(message)
3:  auipc t3, %pcrel_hi(counter)
    lw t4, %pcrel_lo(3b)(t3)
    sw a2, %pcrel_lo(3b)(t3)
    lw t5, counter
    sw t5, counter, t6
    rdcycle a3
    rdcycleh a3
    rdinstret a3
    rdinstreth a3
    csrr a4, mcycle
    csrw mcycle, a4
    csrs mcycle, a4
    csrc mcycle, a4
    csrwi mcycle, 1
    csrsi mcycle, 2
    csrci mcycle, 3
    mul a5, a2, a1
    mulh a5, a2, a1
    div a5, a2, a1
    remu a5, a2, a1
    fence
    fence iorw, ow
    jal helper
    jalr a0
    jalr a1, 4
    jr a0
    tail helper
    .size main, . - main
helper:
    lw ra, 12(sp)
    addi sp, sp, 16
    ret
    j helper
    .section .rodata
message: .asciz "sum\tdone\n"
    .ascii "\v\a\e\q\x41g\0\1234\"\\", "two", ""
    .data
    .set DOUBLE, N * 2
    .p2align 2
table: .word 1, 2, 3, 4, DOUBLE, table, message + 3, . - table
    .half 0xbeef, -2
    .byte 'x', 0x7f, -1
    .balign 4
counter: .word 0
    .bss
    .align 4
scratch: .zero 64
"""


def test_program_equals_gnu(binutils, tmp_path):
    ours = assert_same_as_gnu(binutils, [("prog.s", PROGRAM)], tmp_path)
    assert ours.entry == 0x8000_0000


ALIGNMENT = r"""
    nop
    .byte 1
    .align 3
    nop
    .half 3
    .p2align 2
    nop
    .byte 2, 3, 4
    .balign 16, , 4
    .byte 5
    .balign 8, , 7
    nop
    .align 2, 0
    .byte 6
    .align 4, 0x55
    nop
    .ascii "odd"
    .data
    .byte 1
    .align 3
    .word 7
    .byte 9
    .section .rodata
    .string "a"
    .balign 4, 0xee
    .string "bcdef"
"""


def test_alignment_quirks_equal_gnu(binutils, tmp_path):
    assert_same_as_gnu(binutils, [("align.s", ALIGNMENT)], tmp_path)


def test_li_values_equal_gnu(binutils, tmp_path):
    rng = random.Random(20261213)
    edges = [0, 1, -1, 2047, 2048, -2048, -2049, 0x7FF, 0x800, 0xFFF, 0x1000, 0x7FFFF800,
             0x7FFFFFFF, 0x80000000, 0x80000800, 0xFFFFF7FF, 0xFFFFF800, 0xFFFFFFFF,
             -0x80000000, 0x12345678, 0xABCDE000]
    values = edges + [rng.randrange(-(1 << 31), 1 << 32) for _ in range(300)]
    values += [rng.randrange(-4096, 4096) << rng.randrange(0, 20) for _ in range(100)]
    values = [v for v in values if -(1 << 31) <= v < (1 << 32)]
    text = "".join(f"    li x{1 + i % 31}, {v}\n" for i, v in enumerate(values))
    assert_same_as_gnu(binutils, [("li.s", text)], tmp_path)


EXPRESSIONS = r"""
    .data
s:  .word 1 + 2 << 3, 1 | 2 + 3, -7 / 2, -7 % 2, 1 == 1, 1 < 2, 2 && 3, 0 || 5
    .word !5, !0, 5 ! 1, ~0 & 0xff, 'a', 010, 0b101, (1 + 2) * 3, 6 / 4 * 4
    .word e - s, . - s, 1 << 31, 0xffffffff, -0x80000000, 3 ^ 5 & 6, 100 >> 2 >> 1
    .half 'z' - 'a', -1
    .byte e - s - 40
e:
"""


def test_expressions_equal_gnu(binutils, tmp_path):
    assert_same_as_gnu(binutils, [("expr.s", EXPRESSIONS)], tmp_path)


def test_two_files_equal_gnu(binutils, tmp_path):
    a = ".globl f, shared\nf: addi a0, a0, 1\nret\nlocal: .byte 1\n.data\nshared: .word f\n"
    b = (".globl _start\n_start: call f\nla a1, shared\nlw a2, shared\nlocal: j local\n"
         ".data\n.word local\n.section .rodata\n.asciz \"b\"\n")
    assert_same_as_gnu(binutils, [("a.s", a), ("b.s", b)], tmp_path)


def test_numeric_labels_and_insn_equal_gnu(binutils, tmp_path):
    text = ("1: j 1f\n1: j 1b\n2: bnez a0, 1b\n1: j 2b\n10: beq a0, a1, 10b\n"
            ".insn r CUSTOM_0, 0, 5, a0, a1, a2\n.insn r 0x2b, 7, 0x7f, t0, t1, t2\n"
            ".insn i CUSTOM_1, 4, a0, a1, -1\n.insn i LOAD, 2, a0, 8(sp)\n"
            ".insn s STORE, 1, a0, -4(sp)\n.insn b BRANCH, 1, a0, a1, 1b\n"
            ".insn u LUI, a0, 0xfffff\n.insn j JAL, x0, 10b\n.insn sb BRANCH, 0, a0, a0, .\n"
            ".insn uj JAL, ra, .\n")
    assert_same_as_gnu(binutils, [("labels.s", text)], tmp_path)


def test_gnu_tools_read_our_elf(binutils, tmp_path):
    objdump, readelf = binutils.objdump, binutils.readelf
    program = assemble([("prog.s", PROGRAM)])
    elf = tmp_path / "ours.elf"
    write_elf(elf, program.entry, program.sections, program.symbols)
    dis = subprocess.run([objdump, "-d", str(elf)], capture_output=True, text=True, check=True)
    assert "80000000 <_start>:" in dis.stdout
    assert "<main>:" in dis.stdout and "<helper>:" in dis.stdout
    assert "li\ta7,93" in dis.stdout
    info = subprocess.run([readelf, "-a", "-W", str(elf)], capture_output=True, text=True)
    assert info.returncode == 0 and "Warning" not in info.stderr
    assert "Entry point address:               0x80000000" in info.stdout
    lines = [line.split() for line in info.stdout.splitlines()]
    main_sym = next(f for f in lines if f[-1:] == ["main"] and len(f) == 8)
    assert main_sym[3:5] == ["FUNC", "GLOBAL"] and int(main_sym[2]) > 0


@pytest.mark.parametrize("flag", ["--bin", "--hex"])
def test_cli_images_match_gnu(binutils, tmp_path, flag):
    from spikekal.commands.cli import main

    src = tmp_path / "prog.s"
    src.write_text(PROGRAM)
    out = tmp_path / "out"
    assert main(["asm", str(src), flag, str(out)]) == 0
    expected = binutils.binary(binutils.link([("prog.s", PROGRAM)], tmp_path, "gnu.elf"))
    if flag == "--bin":
        assert out.read_bytes() == expected
    else:
        lines = out.read_text().splitlines()
        assert lines[0] == "@00000000"
        padded = expected + bytes(-len(expected) % 4)
        assert [int(w, 16) for w in lines[1:]] == [
            int.from_bytes(padded[i:i + 4], "little") for i in range(0, len(padded), 4)]


SECTION_CASES = {
    # only .text starts 4-byte aligned; other code sections start at 1 (a nop may be odd)
    "text_subsections": '.section .text.foo,"ax",@progbits\n.byte 1\n.text\nnop\n'
                        '.section .text.bar\n.half 2\nnop\n',
    # within a file GNU's object order is .text, .data, .bss, then others as created
    "small_data": '.section .sdata,"aw"\n.word 1\n.section .sbss,"aw",@nobits\n.zero 4\n'
                  '.section .srodata,"a"\n.byte 3\n.data\n.byte 4\n.bss\n.align 3\n.zero 1\n',
    "bss_zero_data": ".bss\n.byte 0\n.word 0\n.align 4\nx: .zero 3\n.text\nla a0, x\n",
    "data_alignment": ".data\n.byte 1\n.balign 8, 0xaa\n.byte 2\n.p2align 3,,3\n.byte 3\n",
    "start_first": '.text\nnop\n.section .text.start,"ax"\n.globl _start\n_start: j _start\n',
    "fill_and_space": ".data\n.fill 3, 1, 0x1ff\n.fill 2, 2, 0x12345678\n.fill 2, 3, 0x12345678\n"
                      ".fill 1, 8, -1\n.fill 2, 4, 7\n.fill 2\n.fill 1, 0, 5\n.skip 3, 9\n"
                      ".space 2\n",
    # GNU relaxes an out-of-range conditional branch to a label of its own section into
    # the inverse branch over a jal; one relaxation can push another branch out of range
    "far_branches": "back: nop\n.zero 4096\nb1: beq a0, a1, near\nbnez a0, far\nbgt a0, a1, far\n"
                    "bleu a1, a2, back\n.zero 4076\nnear: nop\n.align 4\n.zero 8000\n"
                    "far: blt a0, a1, back\nbeq a0, a1, .+4094\nbne a0, a1, .-4096\n",
    "named_subsections": ".section .data.x\n.byte 1\n.section .rodata.str\n.asciz \"s\"\n"
                         ".section .bss.y\n.zero 2\n.section .rodata1\n.byte 9\n",
}


@pytest.mark.parametrize("name", SECTION_CASES)
def test_section_rules_equal_gnu(binutils, name, tmp_path):
    assert_same_as_gnu(binutils, [(f"{name}.s", SECTION_CASES[name])], tmp_path)


WEAK_AND_BLOCKS = """
    .weak handler, missing
    .globl _start
_start:
    call handler
    la a0, missing
    .pushsection .data
d1: .word handler
    .popsection
    nop
    .section .rodata
    .byte 1
    .previous
    ret
    .previous
    .byte 2
    .text
    .rept 3
    addi a0, a0, 1
    .rept 2
    nop
    .endr
    .endr
    .org 0x60
handler:
    ret
"""
STRONG = ".globl handler\nhandler: li a0, 7\nret\n"


@pytest.mark.parametrize("files", [["w.s"], ["w.s", "strong.s"], ["strong.s", "w.s"]])
def test_weak_sections_stack_rept_org_equal_gnu(binutils, files, tmp_path):
    """A strong definition beats .weak in either file order, an undefined weak is 0;
    .pushsection/.popsection/.previous, nested .rept and .org."""
    texts = {"w.s": WEAK_AND_BLOCKS, "strong.s": STRONG}
    ours = assert_same_as_gnu(binutils, [(f, texts[f]) for f in files], tmp_path)
    handlers = [s.binding for s in ours.symbols if s.name == "handler"]
    assert handlers == (["weak"] if files == ["w.s"] else ["global"])


FIRMWARE = FIRMWARE


@pytest.mark.parametrize("example", sorted(p.stem for p in (FIRMWARE / "examples").glob("*.c")))
def test_gcc_output_of_the_firmware_examples_equals_gnu(binutils, gcc, example, tmp_path):
    """GCC -O2 -S output (with crt0 preprocessed): the directives and pseudo-instructions a
    compiler writes (.attribute, .option nopic, .section ... "aMS", sgt, ...)."""
    flags = ["-march=rv32im_zicsr", "-mabi=ilp32", "-O2", "-ffreestanding",
             f"-I{FIRMWARE / 'include'}"]
    crt0, c_asm = tmp_path / "crt0.s", tmp_path / f"{example}.s"
    subprocess.run([gcc.path, *flags, "-E", str(FIRMWARE / "crt0.S"), "-o", str(crt0)], check=True)
    subprocess.run([gcc.path, *flags, "-S", str(FIRMWARE / "examples" / f"{example}.c"), "-o",
                    str(c_asm)], check=True)
    sources = [("crt0.s", crt0.read_text()), (f"{example}.s", c_asm.read_text())]
    build = tmp_path / "gnu"
    build.mkdir()
    ours = assert_same_as_gnu(binutils, sources, build)
    assert any(s.name == "main" and s.kind == "func" for s in ours.symbols)


MACROS_AND_CONDITIONALS = r"""
.macro SAVE reg, off=0
  sw \reg, \off(sp)
.endm
.macro TWICE insn:req, a, b
  \insn \a, \b, 1
  \insn \a, \b, 2
.endm
.macro LBL n
L\n\(): nop
lbl\@: addi a0, a0, \n
.endm
.equ FLAG, 1
.if FLAG
  nop
.else
  ebreak
.endif
.ifdef FLAG
  li a0, 1
.endif
.ifndef NOPE
  li a0, 2
.elseif 1
  li a0, 3
.endif
.if 0
  .if 1
   ebreak
  .endif
.elseif FLAG - 1
  ebreak
.else
  li a0, 4
.endif
.ifeq FLAG - 1
 li a0, 5
.endif
.ifne FLAG
 li a0, 6
.endif
.ifgt FLAG
 li a0, 7
.endif
SAVE a0
SAVE a1, 8
TWICE addi, a0, a1
LBL 3
LBL 4
j L3
.macro OUTER x, n
 SAVE \x, 4
 .rept 2
 .if \n == 9
 ebreak
 .endif
 nop
 .endr
.endm
OUTER s1, 8
.equ NINE, 9
OUTER s2, NINE
.irp r, a0, a1, t0
  addi \r, \r, 1
.endr
.rept 2
.irp n, 1, 2
 li a0, \n
.endr
.endr
.irpc c, 123
 li a1, \c
.endr
.irp r
 nop
.endr
.macro M
.irp x, 5
li a2, \x + \@
.endr
.endm
M
M
"""


def test_macros_and_conditionals_equal_gnu(binutils, tmp_path):
    r"""Parameters with defaults and :req, \@ (expansions so far, nested ones included),
    \(), nested .if/.elseif/.else, .ifXX comparisons, .rept inside a macro, .irp/.irpc
    (also nested in .rept and in a macro whose \@ the .irp body uses)."""
    assert_same_as_gnu(binutils, [("macros.s", MACROS_AND_CONDITIONALS)], tmp_path)


def random_program(seed: int, lines: int = 300) -> str:
    """A random but valid program: every non-NFU table row with random operands, the
    pseudo-instructions, labels (named and numeric), data and alignment in .text."""
    from spikekal.isa.table import CSRS, INSTRUCTIONS

    rng = random.Random(seed)
    regs = ["zero", "ra", "sp", "gp", "tp", "t0", "t1", "s0", "fp", "a0", "a7", "s11", "t6"]
    regs += [f"x{i}" for i in range(32)]
    labels = [f"L{i}" for i in range(12)] + ["1f", "1b"]
    reg = lambda: rng.choice(regs)  # noqa: E731
    target = lambda: rng.choice(labels)  # noqa: E731
    value = lambda: str(rng.randint(-(1 << 31), (1 << 32) - 1))  # noqa: E731
    operand = {
        "rd": reg, "rs1": reg, "rs2": reg, "imm": lambda: str(rng.randint(-2048, 2047)),
        "shamt": lambda: str(rng.randint(0, 31)),
        "mem": lambda: f"{rng.randint(-2048, 2047)}({reg()})", "btarget": target,
        "jtarget": target, "uimm": lambda: hex(rng.randint(0, 0xFFFFF)),
        "csr": lambda: rng.choice([*CSRS, hex(rng.randint(0, 0xFFF))]),
        "zimm": lambda: str(rng.randint(0, 31)),
        "pred": lambda: "".join(c for c in "iorw" if rng.random() < 0.6) or "w",
        "succ": lambda: "".join(c for c in "iorw" if rng.random() < 0.6) or "r",
    }
    pseudo: list[Callable[..., str]] = [
              lambda: "nop", lambda: f"li {reg()}, {value()}", lambda: f"la {reg()}, {target()}",
              lambda: f"mv {reg()}, {reg()}", lambda: f"not {reg()}, {reg()}",
              lambda: f"neg {reg()}, {reg()}", lambda: f"j {target()}", lambda: f"jr {reg()}",
              lambda: f"jal {target()}", lambda: f"jalr {reg()}", lambda: f"call {target()}",
              lambda: f"tail {target()}", lambda: "ret", lambda: f"lw {reg()}, {target()}",
              lambda: f"sw {reg()}, {target()}, t0", lambda: "fence",
              lambda: f"lui {reg()}, %hi({target()})", lambda: f"addi {reg()}, {reg()}, "
                                                             f"%lo({target()})",
              lambda: f"csrr {reg()}, cycle", lambda: f"csrw mcycle, {reg()}",
              lambda: "csrwi mcycle, 5", lambda: f"rdinstreth {reg()}",
              lambda: f"sgt {reg()}, {reg()}, {reg()}"]
    pseudo += [lambda n=n: f"{n} {reg()}, {target()}"
               for n in ("beqz", "bnez", "blez", "bgez", "bltz", "bgtz")]
    pseudo += [lambda n=n: f"{n} {reg()}, {reg()}, {target()}"
               for n in ("bgt", "ble", "bgtu", "bleu")]
    pseudo += [lambda n=n: f"{n} {reg()}, {reg()}" for n in ("seqz", "snez", "sltz", "sgtz")]
    data = [lambda: f".byte {rng.randint(-128, 255)}",
            lambda: f".half {rng.randint(-32768, 65535)}", lambda: f".word {target()[:2]}",
            lambda: f".word {value()}", lambda: '.ascii "ab\\n"', lambda: '.asciz "x"',
            lambda: f".align {rng.randint(0, 4)}", lambda: ".zero 3", lambda: ".space 5, 7"]
    rows = [i for i in INSTRUCTIONS if i.unit != "nfu"]  # GNU knows NFU rows only as .insn
    out = [".globl _start", "_start:", "1:"]
    placed = set()
    for _ in range(lines):
        r = rng.random()
        if r < 0.08:
            free = [name for name in labels[:12] if name not in placed]
            if free:
                placed.add(free[0])
                out.append(f"{free[0]}:")
            out.append("1:")
        elif r < 0.55:
            row = rng.choice(rows)
            out.append(f"  {row.name} " + ", ".join(operand[k]() for k in row.operands))
        elif r < 0.9:
            out.append("  " + rng.choice(pseudo)())
        else:  # data in code, then realign (GNU skips code alignment of 4 or less)
            out += ["  " + rng.choice(data)(), "  .align 3"]
    out += [f"{name}: nop" for name in labels[:12] if name not in placed]
    out += ["1: nop", ".data", ".word 1", ".bss", ".zero 4"]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("seed", range(1, 6))
def test_random_programs_equal_gnu(binutils, seed, tmp_path):
    """Differential test against GNU on generated programs (seed in the test id)."""
    assert_same_as_gnu(binutils, [(f"random{seed}.s", random_program(seed))], tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100, 300))
def test_many_random_programs_equal_gnu(binutils, seed, tmp_path):
    assert_same_as_gnu(binutils, [(f"random{seed}.s", random_program(seed, 1500))], tmp_path)
