"""Fuzzing the assembler: random sources from its own vocabulary, and mutated corpus
files through ``spikekal asm``. Every example must assemble or fail with positioned
diagnostics, within the time and memory bounds, and a failing run writes nothing."""
import os
import tempfile
from pathlib import Path

from hypothesis import strategies as st

from spikekal.toolchain.asm import AsmError, assemble
from spikekal.toolchain.asm.assembler import FORMS
from spikekal.toolchain.asm.directives import HANDLERS
from spikekal.toolchain.elf import ELF_MAGIC, elf_bytes, read_elf
from spikekal.machine.memory_map import RAM_BASE
from tests.support.fuzzing import assert_documented_end, budgets, cli, run_property
from tests.support.paths import CORPUS

CORPUS_FILES = sorted(CORPUS.glob("*.s"))
RAM = 64 << 10

WORDS = sorted(FORMS) + sorted(HANDLERS) + [".endr", ".endm", ".rept", ".macro", ".irp", "M"]
REGISTERS = ["zero", "ra", "sp", "a0", "a1", "t0", "s1", "x31", "x32", "fp", "q9"]
SYMBOLS = ["x", "y", "_start", "loop", ".", "__stack_top", ".Lz", "1b", "1f", "\\a", "\\@", "M a"]
NUMBERS = st.one_of(
    st.integers(-20, 300).map(str),
    st.integers(-(1 << 70), 1 << 70).map(str),
    st.integers(0, 1 << 66).map(hex),
    st.sampled_from(["0x", "0b2", "08", "'a'", "'\\n", "65536", "16777216", "0x7fffffff",
                     "0xffffffffffffffff", "0x10000000000000002a", "1" * 30]),
)
OPERATORS = ["+", "-", "*", "/", "%", "<<", ">>", "&", "|", "^", "!", "~", "==", "<", "&&",
             "||", "(", ")", "(", ")", ","]
PIECES = st.one_of(NUMBERS, st.sampled_from(REGISTERS + SYMBOLS + OPERATORS),
                   st.sampled_from(["%hi(", "%lo(", "%pcrel_hi(", "%pcrel_lo(", '"str\\n"',
                                    '"', "#", "/*", "*/", ";", ":", "=", "@function"]),
                   st.text(max_size=3))


@st.composite
def lines(draw):
    label = draw(st.sampled_from(["", "", "", "x: ", "1: ", "loop: ", "y:"]))
    head = draw(st.sampled_from(WORDS))
    operands = draw(st.lists(PIECES, max_size=8))
    joiner = draw(st.sampled_from([", ", " ", ","]))
    return label + head + " " + joiner.join(operands)


SOURCES = st.lists(lines(), max_size=25).map("\n".join)


def assembles_or_reports(text: str) -> None:
    """The program fits the RAM and survives an ELF round trip, or every diagnostic is
    positioned inside the file (or about the whole program)."""
    n_lines = max(1, len(text.splitlines()))
    try:
        program = assemble([("t.s", text)], ram_size=RAM)
    except AsmError as exc:
        assert any(d.severity == "error" for d in exc.diagnostics)
        for d in exc.diagnostics:
            assert d.severity in ("error", "warning") and d.message
            assert d.file is None or (d.file == "t.s" and 1 <= d.line <= n_lines and d.col >= 1)
        return
    start, data = program.image()
    assert RAM_BASE <= start and start + len(data) <= RAM_BASE + RAM
    raw = elf_bytes(program.entry, program.sections, program.symbols)
    with tempfile.NamedTemporaryFile(suffix=".elf") as f:
        f.write(raw)
        f.flush()
        again = read_elf(f.name)
    assert [(s.name, s.addr, s.size) for s in again.sections] == [
        (s.name, s.addr, s.size) for s in program.sections]


# The examples, and what fuzzing found (each once a crash or an unbounded run).
SOURCE_REGRESSIONS = [
    ".rept 65536\n.rept 65536\n.space 16777216\n.endr\n.endr",
    "li a0, " + "(" * 2000 + "1" + ")" * 2000,
    "li a0, 0x10000000000000002a",
    ".macro M a\nM \\a\\a\n.endm\nM x",
    ".macro M\n.byte 1\n.endm\nM",   # the end-of-file padding after an expansion crashed
]


@budgets(slow=4000)
def test_random_sources_assemble_or_report(examples):
    run_property("asm-random", examples, SOURCES, assembles_or_reports, SOURCE_REGRESSIONS)


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(CORPUS_FILES)).read_bytes())
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["insert", "delete", "replace", "duplicate", "byte"]))
        at = draw(st.integers(0, len(data)))
        if kind == "insert":
            data[at:at] = draw(PIECES).encode("utf-8", "surrogatepass")
        elif kind == "delete":
            del data[at:at + draw(st.integers(1, 40))]
        elif kind == "replace":
            data[at:at + 1] = draw(st.sampled_from(WORDS + REGISTERS + SYMBOLS)).encode()
        elif kind == "duplicate":
            data[at:at] = data[at:at + draw(st.integers(1, 200))]
        else:
            data[at:at] = bytes([draw(st.integers(0, 255))])
    return bytes(data)


def asm_command_writes_all_or_nothing(source: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        src, elf, bin_ = Path(tmp, "m.s"), Path(tmp, "m.elf"), Path(tmp, "m.bin")
        src.write_bytes(source)
        elf.write_bytes(b"an earlier build")
        status, _, err = cli(["asm", src, "-o", elf, "--bin", bin_, "--ram-size", f"{RAM}"])
        assert_documented_end("asm", status, err, (0, 1, 2))
        if status == 0:
            assert elf.read_bytes()[:4] == ELF_MAGIC and bin_.exists()
        else:
            assert elf.read_bytes() == b"an earlier build" and not bin_.exists()
        assert sorted(os.listdir(tmp)) == sorted(p.name for p in (src, elf, bin_) if p.exists())


@budgets(slow=1500, default=100)
def test_mutated_corpus_through_the_command(examples):
    run_property("asm-mutated", examples, mutated(), asm_command_writes_all_or_nothing)
