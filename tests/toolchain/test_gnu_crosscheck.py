"""Cross-check against GNU binutils on the corpus in tests/toolchain/asm/corpus/.

For every corpus file: our assembler's bytes equal those of riscv64-unknown-elf-as + ld
(firmware/spikekal/firmware/link.ld) + objcopy (NFU rows given to GNU in their table
``.insn`` form); our disassembly of GNU's ELF equals objdump's (both styles) but for NFU
words, which objdump cannot name; and asm -> disasm --asm -> asm reproduces the bytes.
"""
import re
import subprocess
from pathlib import Path

import pytest

from spikekal.toolchain.asm import assemble
from spikekal.toolchain.disasm import disassemble_word, source_text
from spikekal.toolchain.elf import Section, read_elf, write_elf
from spikekal.isa.table import BY_NAME, INSTRUCTIONS, insn_form
from tests.support.gnu import assert_matches_objdump
from tests.support.paths import CORPUS

CORPUS_FILES = sorted(CORPUS.glob("*.s"))

# The pseudo-instructions and directives the corpus must cover (docs/assembler.md).
PSEUDOS = ("li la mv not neg nop j jr jal jalr call tail ret beqz bnez blez bgez bltz bgtz "
           "bgt ble bgtu bleu seqz snez sltz sgtz csrr csrw csrs csrc rdcycle rdcycleh "
           "rdinstret rdinstreth").split()
DIRECTIVES = (".text .data .bss .section .globl .local .align .p2align .balign .word .half "
              ".byte .zero .space .ascii .asciz .string .equ .set .option .insn").split()
RELOCS = ("%hi(", "%lo(", "%pcrel_hi(", "%pcrel_lo(")

_NFU_LINE = re.compile(r"^(\s*(?:\w+:)?\s*)(nfu\.[\w.]+)\s*([^#]*?)\s*(#.*)?$")


def gnu_source(text: str) -> str:
    """The corpus text for GNU as: each NFU mnemonic replaced by its table ``.insn`` form."""
    out = []
    for line in text.splitlines():
        m = _NFU_LINE.match(line)
        if m and m.group(2) in BY_NAME:
            instr = BY_NAME[m.group(2)]
            texts = [v.strip() for v in m.group(3).split(",")]
            values = dict(zip(instr.operands, texts, strict=True))
            line = m.group(1) + re.sub(r"\b(rd|rs1|rs2|imm)\b",
                                       lambda t: values.get(t.group(1), "x0"),  # noqa: B023
                                       insn_form(instr))
        out.append(line)
    return "\n".join(out) + "\n"


def gnu_build(binutils, text: str, tmp: Path, stem: str) -> Path:
    """Assemble (with line tables) and link ``text`` with GNU binutils; returns the ELF path."""
    return binutils.link([(f"{stem}.s", gnu_source(text))], tmp, f"{stem}.elf", debug=True)


def flat_image(sections: list[Section]) -> bytes:
    """What ``objcopy -O binary`` makes of these sections: contents from the lowest loaded
    address, gaps zero-filled, bss left out."""
    loaded = [s for s in sections if s.kind != "bss" and s.data]
    if not loaded:
        return b""
    base = min(s.addr for s in loaded)
    image = bytearray(max(s.addr + len(s.data) for s in loaded) - base)
    for s in loaded:
        image[s.addr - base:s.addr - base + len(s.data)] = s.data
    return bytes(image)


def source_line(binutils, elf: Path, addr: int) -> str:
    """``file:line`` of the GNU-assembled address (from the DWARF line table)."""
    out = subprocess.run([binutils.addr2line, "-e", str(elf), f"{addr:#x}"], capture_output=True,
                         text=True).stdout.strip()
    return out.replace(str(elf.parent) + "/", "")


def describe_differences(binutils, gnu_sections, our_sections, gnu_elf) -> list[str]:
    """One line per differing section layout or word: source line, address, both words."""
    problems = []
    ours = {s.name: s for s in our_sections}
    for g in gnu_sections:
        o = ours.get(g.name)
        if o is None:
            if g.size:
                problems.append(f"section {g.name} missing in ours (GNU: {g.size} bytes "
                                f"at {g.addr:#x})")
            continue
        if (o.addr, o.size, o.kind) != (g.addr, g.size, g.kind):
            problems.append(f"section {g.name}: GNU {g.kind} {g.size} bytes at {g.addr:#x}, "
                            f"ours {o.kind} {o.size} bytes at {o.addr:#x}")
        for off in range(0, min(len(g.data), len(o.data)), 4):
            gw, ow = g.data[off:off + 4], o.data[off:off + 4]
            if gw != ow:
                addr = g.addr + off
                gv, ov = int.from_bytes(gw, "little"), int.from_bytes(ow, "little")
                problems.append(
                    f"{source_line(binutils, gnu_elf, addr)}: {g.name}+{off:#x} ({addr:#x}): "
                    f"expected "
                    f"{gv:08x} ({disassemble_word(gv, addr)}), got {ov:08x} "
                    f"({disassemble_word(ov, o.addr + off)})")
    for name in set(ours) - {g.name for g in gnu_sections}:
        if ours[name].size:
            problems.append(f"section {name} only in ours ({ours[name].size} bytes)")
    return problems


def assemble_ours(path: Path):
    return assemble([(path.name, path.read_text())])


@pytest.mark.parametrize("src", CORPUS_FILES, ids=lambda p: p.stem)
def test_bytes_equal_gnu(binutils, src, tmp_path):
    gnu_elf = gnu_build(binutils, src.read_text(), tmp_path, src.stem)
    program = assemble_ours(src)
    gnu_sections = read_elf(gnu_elf).sections
    problems = describe_differences(binutils, gnu_sections, program.sections, gnu_elf)
    assert not problems, "\n".join(problems[:20])
    assert flat_image(program.sections) == binutils.binary(gnu_elf)


@pytest.mark.parametrize("aliases", [True, False], ids=["aliases", "no-aliases"])
@pytest.mark.parametrize("src", CORPUS_FILES, ids=lambda p: p.stem)
def test_disassembly_matches_objdump(binutils, src, aliases, tmp_path):
    assert_matches_objdump(binutils, gnu_build(binutils, src.read_text(), tmp_path, src.stem),
                           aliases)


@pytest.mark.parametrize("aliases", [True, False], ids=["aliases", "no-aliases"])
@pytest.mark.parametrize("src", CORPUS_FILES, ids=lambda p: p.stem)
def test_gnu_reassembles_our_disassembly(binutils, src, aliases, tmp_path):
    """disasm --asm of GNU's ELF, assembled again by GNU, gives GNU's bytes."""
    elf = gnu_build(binutils, src.read_text(), tmp_path, src.stem)
    again = gnu_build(binutils, source_text(elf, aliases), tmp_path, src.stem + ".again")
    assert binutils.binary(again) == binutils.binary(elf)


@pytest.mark.parametrize("aliases", [True, False], ids=["aliases", "no-aliases"])
@pytest.mark.parametrize("src", CORPUS_FILES, ids=lambda p: p.stem)
def test_round_trip_through_our_tools(src, aliases, tmp_path):
    """asm -> ELF -> disasm --asm -> asm is byte-identical (our assembler both times)."""
    first = assemble([(src.name, src.read_text())])
    elf = tmp_path / "first.elf"
    write_elf(elf, first.entry, first.sections, first.symbols)
    text = source_text(elf, aliases)
    second = assemble([("disassembled.s", text)])
    key = [(s.name, s.addr, s.kind, s.size, s.data) for s in first.sections]
    assert [(s.name, s.addr, s.kind, s.size, s.data) for s in second.sections] == key, text


def _corpus_text() -> str:
    return "\n".join(p.read_text() for p in CORPUS_FILES)


def _mnemonics(text: str) -> set[str]:
    words = set()
    for line in text.splitlines():
        line = line.split("#")[0]
        for stmt in line.split(";"):
            stmt = re.sub(r"^\s*(\w+:)?\s*", "", stmt)
            if stmt:
                words.add(stmt.split()[0])
    return words


def test_corpus_covers_every_instruction_pseudo_and_directive():
    text = _corpus_text()
    used = _mnemonics(text)
    missing = [i.name for i in INSTRUCTIONS if i.name not in used]
    missing += [p for p in PSEUDOS if p not in used]
    missing += [d for d in DIRECTIVES if d not in used]
    missing += [r for r in RELOCS if r not in text]
    for form in ("r", "i", "s", "b", "u", "j"):
        if not re.search(rf"^\s*\.insn\s+{form}\s", text, re.M):
            missing.append(f".insn {form}")
    if not re.search(r"\b\d+[bf]\b", text):
        missing.append("numeric local label references")
    assert not missing, missing
