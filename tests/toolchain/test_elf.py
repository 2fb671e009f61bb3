"""ELF32 writer/reader: round trip, GNU tools reading our files, reading GNU-linked files,
and every refusal the loader promises (non-ELF, non-RISC-V, 64-bit, big-endian, ...)."""
import struct
import subprocess

import pytest

from spikekal.toolchain.elf import Section, Symbol, load_image, read_elf, write_elf
from spikekal.errors import UserError

RAM = 0x8000_0000
# addi a0,x0,0 ; addi a7,x0,81 ; ecall ; jal x0,0  (hand-encoded, RISC-V spec ch. 2)
TEXT = bytes.fromhex("13050000" "93081005" "73000000" "6f000000")


def _sample(path):
    sections = [Section(".text", RAM, TEXT, "text"),
                Section(".data", RAM + 0x12, b"hello\0", "data"),
                Section(".bss", RAM + 0x18, b"", "bss", 64)]
    symbols = [Symbol("_start", RAM, 16, ".text", "global", "func"),
               Symbol("loop", RAM + 12, 0, ".text", "local", "notype"),
               Symbol("msg", RAM + 0x12, 6, ".data", "global", "object"),
               Symbol("K", 42, 0, None, "local", "notype")]
    write_elf(path, RAM + 4, sections, symbols)
    return sections, symbols


def test_round_trip(tmp_path):
    path = tmp_path / "a.elf"
    sections, symbols = _sample(path)
    image = read_elf(path)
    assert image.entry == RAM + 4
    assert image.sections == sections
    assert sorted(image.symbols, key=lambda s: s.name) == sorted(symbols, key=lambda s: s.name)
    assert image.segments == [(RAM, TEXT), (RAM + 0x12, b"hello\0"), (RAM + 0x18, bytes(64))]
    assert load_image(path, RAM, 1 << 18) == (RAM + 4, image.segments)


def test_readelf_and_objdump_read_our_file(binutils, tmp_path):
    readelf = binutils.readelf
    objdump = binutils.objdump
    path = tmp_path / "a.elf"
    _sample(path)
    out = subprocess.run([readelf, "-a", "-W", str(path)], capture_output=True, text=True,
                         check=True)
    assert out.stderr == ""
    text = out.stdout
    assert "ELF32" in text and "RISC-V" in text and "EXEC (Executable file)" in text
    assert "Entry point address:               0x80000004" in text
    assert "Flags:                             0x0" in text
    for line in ("NOBITS          80000018", "FUNC    GLOBAL DEFAULT    1 _start",
                 "OBJECT  GLOBAL DEFAULT    2 msg", "NOTYPE  LOCAL  DEFAULT  ABS K"):
        assert line in text
    assert text.count("  LOAD ") == 3
    dis = subprocess.run([objdump, "-d", str(path)], capture_output=True, text=True,
                         check=True).stdout
    assert "80000000 <_start>:" in dis and "8000000c <loop>:" in dis
    assert "ecall" in dis and "j\t8000000c <loop>" in dis


def test_reads_gnu_linked_elf(binutils, tmp_path):
    gas = binutils.gas
    ld = binutils.ld
    src = tmp_path / "g.s"
    src.write_text(".globl _start\n.text\n_start: lui a0, 0x12345\n  addi a0, a0, 0x678\n"
                   "1: j 1b\n.data\nmsg: .word 0xcafef00d\n.bss\nbuf: .zero 32\n")
    subprocess.run([gas, "-march=rv32im", "-mabi=ilp32", "-o", str(tmp_path / "g.o"), str(src)],
                   check=True)
    # -n: do not map the ELF headers into the first segment (they would lie below the RAM).
    subprocess.run([ld, "-m", "elf32lriscv", "-n", "-Ttext=0x80000000", "-Tdata=0x80000100",
                    "-o", str(tmp_path / "g.elf"), str(tmp_path / "g.o")], check=True)
    image = read_elf(tmp_path / "g.elf")
    assert image.entry == RAM
    by_name = {s.name: s for s in image.sections}
    assert by_name[".text"].data == bytes.fromhex("37553412" "13058567" "6f000000")
    assert by_name[".data"].addr == RAM + 0x100 and by_name[".data"].data == bytes.fromhex(
        "0df0feca")
    assert by_name[".bss"].kind == "bss" and by_name[".bss"].size == 32
    syms = {s.name: s for s in image.symbols}
    assert syms["_start"].value == RAM and syms["_start"].binding == "global"
    assert syms["msg"].value == RAM + 0x100 and syms["msg"].section_name == ".data"
    _entry, segments = load_image(tmp_path / "g.elf", RAM, 1 << 18)
    memory = {addr + i: b for addr, data in segments for i, b in enumerate(data)}
    assert bytes(memory[RAM + i] for i in range(12)) == by_name[".text"].data
    assert bytes(memory[RAM + 0x100 + i] for i in range(4)) == by_name[".data"].data
    assert all(memory[by_name[".bss"].addr + i] == 0 for i in range(32))


def _patched(tmp_path, offset, value):
    path = tmp_path / "a.elf"
    _sample(path)
    raw = bytearray(path.read_bytes())
    raw[offset:offset + len(value)] = value
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.parametrize("offset, value, message", [
    (4, b"\x02", "64-bit ELF"),
    (5, b"\x02", "big-endian"),
    (18, struct.pack("<H", 62), "not RISC-V"),
    (16, struct.pack("<H", 1), "not an executable"),
])
def test_refuses_foreign_elf(tmp_path, offset, value, message):
    path = _patched(tmp_path, offset, value)
    with pytest.raises(UserError, match=message):
        read_elf(path)
    with pytest.raises(UserError, match=message):
        load_image(path, RAM, 1 << 18)


def test_refuses_non_elf_and_truncated(tmp_path):
    raw = tmp_path / "x.bin"
    raw.write_bytes(TEXT)
    with pytest.raises(UserError, match="not an ELF"):
        read_elf(raw)
    short = tmp_path / "short.elf"
    short.write_bytes(b"\x7fELF\x01\x01")
    with pytest.raises(UserError, match="truncated"):
        read_elf(short)
    with pytest.raises(UserError, match="cannot read"):
        read_elf(tmp_path / "missing.elf")


def test_raw_binary_loads_at_ram_base(tmp_path):
    raw = tmp_path / "x.bin"
    raw.write_bytes(TEXT)
    assert load_image(raw, RAM, 1 << 18, raw=True) == (RAM, [(RAM, TEXT)])
    with pytest.raises(UserError, match="does not fit"):
        load_image(raw, RAM, 8, raw=True)
    with pytest.raises(UserError, match=r"not an ELF file .* give --raw"):
        load_image(raw, RAM, 1 << 18)
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(UserError, match="empty"):
        load_image(empty, RAM, 1 << 18, raw=True)


def test_refuses_segment_outside_or_larger_than_ram(tmp_path):
    path = tmp_path / "a.elf"
    _sample(path)
    with pytest.raises(UserError, match="outside the RAM"):
        load_image(path, RAM + 0x10, 1 << 18)  # .text starts below the RAM
    with pytest.raises(UserError, match="outside the RAM"):
        load_image(path, RAM, 0x20)  # .bss ends past the RAM
    far = tmp_path / "far.elf"
    write_elf(far, 0x2000_0000, [Section(".text", 0x2000_0000, TEXT, "text")], [])
    with pytest.raises(UserError, match="outside the RAM"):
        load_image(far, RAM, 1 << 18)
