"""Fuzzing the ELF reader, the disassembler and the simulator's loader with mutated
executables: every file is refused with a ``UserError`` or read into an image that
the ISS can run (a few thousand instructions) and the disassembler can print. A third
target gives the disassembler pathological counts of labels, data regions and branch
targets (up to 10,000 under ``-m slow``), each within the fuzzing bound of time."""
import struct
import tempfile
from pathlib import Path

from hypothesis import strategies as st

from spikekal.toolchain.asm import assemble
from spikekal.toolchain.disasm import disassemble_file, source_text
from spikekal.toolchain.elf import (EHDR, PHDR, SHDR, Section, Symbol, elf_bytes, load_image,
                                    read_elf)
from spikekal.errors import UserError
from spikekal.engines.iss import Machine, run
from spikekal.machine.memory_map import RAM_BASE
from tests.support.fuzzing import assert_documented_end, budgets, cli, run_property

RAM = 64 << 10
PROGRAM = """
    .globl _start
_start:
    la a0, msg
    lw a1, 0(a0)
    li a7, 93
    ecall
    .data
msg: .word 0x12345678
    .bss
buf: .zero 64
"""


def _base() -> bytes:
    p = assemble([("p.s", PROGRAM)], ram_size=RAM)
    return elf_bytes(p.entry, p.sections, p.symbols)


BASE = _base()
# Offsets of the header fields a mutation aims at: ELF header, program and section headers.
_PHOFF, _SHOFF = struct.unpack_from("<I", BASE, 28)[0], struct.unpack_from("<I", BASE, 32)[0]
_PHNUM, _SHNUM = struct.unpack_from("<H", BASE, 44)[0], struct.unpack_from("<H", BASE, 48)[0]
FIELDS = ([(o, 4) for o in range(24, 36, 4)] + [(o, 2) for o in range(36, EHDR.size, 2)]
          + [(_PHOFF + i * PHDR.size + o, 4) for i in range(_PHNUM) for o in range(0, 32, 4)]
          + [(_SHOFF + i * SHDR.size + o, 4) for i in range(_SHNUM) for o in range(0, 40, 4)])
VALUES = st.one_of(st.sampled_from([0, 1, 2, 3, 4, 16, 32, 40, 0x7F, 0xFF, 0xFFFF, 0x8000_0000,
                                    0x7FFF_FFFF, 0xFFFF_FFFF, len(BASE), len(BASE) + 1]),
                   st.integers(0, 0xFFFF_FFFF))


@st.composite
def mutated_elf(draw):
    data = bytearray(BASE)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["field", "field", "byte", "truncate", "extend"]))
        if kind == "field":
            offset, size = draw(st.sampled_from(FIELDS))
            value = draw(VALUES) & ((1 << (8 * size)) - 1)
            data[offset:offset + size] = value.to_bytes(size, "little")
        elif kind == "byte" and data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif kind == "truncate":
            del data[draw(st.integers(0, len(data))):]
        else:
            data += draw(st.binary(max_size=64))
    return bytes(data)


def readers_refuse_or_agree(data: bytes) -> None:
    """Every reader either raises UserError or works; a loadable image runs on the ISS."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "m.elf")
        path.write_bytes(data)
        for read in (read_elf, lambda p: disassemble_file(p), lambda p: source_text(p),
                     lambda p: disassemble_file(p, raw=True)):
            try:
                read(path)
            except UserError as exc:
                assert str(exc)
        try:
            entry, segments = load_image(path, RAM_BASE, RAM)
        except UserError:
            return
        machine = Machine(RAM)
        machine.load(entry, segments)
        assert run(machine, 5000).instret <= 5000


@budgets(slow=6000)
def test_mutated_elf_files_are_refused_or_read(examples):
    run_property("elf-mutated", examples, mutated_elf(), readers_refuse_or_agree)


def commands_on_a_mutated_elf(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "m.elf")
        path.write_bytes(data)
        status, _, err = cli(["disasm", path])
        assert_documented_end("disasm", status, err, (0, 2))
        status, _, err = cli(["sim", path, "--max-insns", 5000, "--ram-size", RAM])
        assert_documented_end("sim", status, err, range(256))
        assert path.read_bytes() == data


@budgets(slow=2000, default=100)
def test_mutated_elf_files_through_disasm_and_sim(examples):
    run_property("elf-commands", examples, mutated_elf(), commands_on_a_mutated_elf)


NOP, BRANCH_8, JUMP_BACK = 0x00000013, 0x00B50463, 0xFFDFF06F   # nop, beq a0,a1,.+8, j .-4


@st.composite
def crowded_elf(draw, most: int):
    """A text section of up to ``most`` words: nops, branches to the word after next (a
    synthetic label each for --asm) and data words, with up to ``most`` labels and
    mapping symbols anywhere in it."""
    words = draw(st.integers(1, most))
    kinds = draw(st.lists(st.sampled_from([NOP, BRANCH_8, JUMP_BACK, 0]), min_size=1,
                          max_size=4))
    data = b"".join(kinds[k % len(kinds)].to_bytes(4, "little") for k in range(words))
    every = draw(st.sampled_from([1, 2, 3, 7, 1000]))
    symbols = [Symbol(f"l{k}", RAM_BASE + 4 * k, 0, ".text", "local")
               for k in range(0, words, every)]
    if draw(st.booleans()):                          # $d / $x regions, as GNU as marks them
        symbols += [Symbol("$d" if k % 2 else "$x", RAM_BASE + 4 * k * every, 0, ".text",
                           "local") for k in range(words // every)]
    return elf_bytes(RAM_BASE, [Section(".text", RAM_BASE, data, "text")], symbols)


def disassembles_within_the_bound(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "c.elf")
        path.write_bytes(data)
        for read in (disassemble_file, source_text):
            try:
                read(path)
            except UserError as exc:         # --asm: a layout it cannot reproduce
                assert str(exc)


@budgets(slow=60, default=5, soak=600)
def test_crowded_programs_disassemble_within_the_bound(examples):
    # at most 10,000 words: one example in eight runs traced, seven times slower (the
    # 60,000 labels and branches of the issue: tests/commands/test_hostile_sizes.py)
    most = 10_000 if examples > 5 else 1_500
    run_property(f"elf-crowded-{most}", examples, crowded_elf(most),
                 disassembles_within_the_bound)
