"""The RISC-V GNU toolchain as the tests drive it: assemble and link, objcopy, build C.

Tests get a ``Binutils`` or ``Gcc`` from the fixtures of the same names
(tests/conftest.py), which skip the test when the toolchain is missing (.ci/run
installs it). Paths are those of the installed ``spikekal.firmware`` package.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from spikekal.generators import c_headers
from spikekal.toolchain.disasm import disassemble_file
from spikekal.isa.table import decode
from tests.support.tools import require_tool

PREFIX = "riscv64-unknown-elf-"
FIRMWARE = Path(c_headers.include_dir()).parent
LINK_LD = FIRMWARE / "link.ld"
# binutils 2.40 wants Zicsr named explicitly; the instructions are the same.
GAS_FLAGS = ["-march=rv32im_zicsr", "-mabi=ilp32", "-mno-relax"]
# How the SoC and Verilator tests build the C examples.
EXAMPLE_FLAGS = ["-march=rv32im", "-mabi=ilp32", "-O2", "-nostdlib", "-ffreestanding"]


@dataclass(frozen=True)
class Binutils:
    """Paths of the GNU binutils for RISC-V."""

    gas: str
    ld: str
    objcopy: str
    objdump: str
    readelf: str
    addr2line: str

    @classmethod
    def require(cls) -> Binutils:
        """The installed binutils, or skip the test naming the first missing tool."""
        return cls(*(require_tool(PREFIX + tool)
                     for tool in ("as", "ld", "objcopy", "objdump", "readelf", "addr2line")))

    def link(self, sources: list[tuple[str, str]], folder: Path, elf_name: str, *,
             debug: bool = False) -> Path:
        """Write each (file name, text) into ``folder``, assemble it with GNU as and link
        the objects with link.ld into ``folder / elf_name``; ``debug`` adds line tables."""
        objects = []
        for name, text in sources:
            src = folder / name
            src.write_text(text)
            obj = src.with_suffix(".o")
            subprocess.run([self.gas, *GAS_FLAGS, *(["-g"] if debug else []), "-o", str(obj),
                            str(src)], check=True, capture_output=True)
            objects.append(str(obj))
        elf = folder / elf_name
        subprocess.run([self.ld, "-m", "elf32lriscv", "-T", str(LINK_LD), "-o", str(elf),
                        *objects], check=True, capture_output=True)
        return elf

    def binary(self, elf: Path) -> bytes:
        """What ``objcopy -O binary`` makes of ``elf`` (written beside it as ``.bin``)."""
        out = elf.with_suffix(".bin")
        subprocess.run([self.objcopy, "-O", "binary", str(elf), str(out)], check=True)
        return out.read_bytes()


@dataclass(frozen=True)
class Gcc:
    """The RISC-V GCC, building firmware as docs/firmware.md says (crt0.S, link.ld)."""

    path: str

    @classmethod
    def require(cls) -> Gcc:
        """The installed compiler, or skip the test saying it is missing."""
        return cls(require_tool(PREFIX + "gcc"))

    def command(self, source: Path, elf: Path, flags: list[str]) -> list[str]:
        """The command line that compiles ``source`` with crt0.S and links it into ``elf``."""
        return [self.path, *flags, "-I", str(FIRMWARE / "include"), "-T", str(LINK_LD),
                str(FIRMWARE / "crt0.S"), str(source), "-o", str(elf)]

    def example(self, folder: Path, name: str) -> Path:
        """The C example ``name`` (firmware/spikekal/firmware/examples) built into ``folder``."""
        elf = folder / f"{name}.elf"
        subprocess.run(self.command(FIRMWARE / "examples" / f"{name}.c", elf, EXAMPLE_FLAGS),
                       check=True)
        return elf


def _objdump(binutils: Binutils, elf: Path, aliases: bool) -> str:
    flags = [] if aliases else ["-M", "no-aliases"]
    return subprocess.run([binutils.objdump, "-d", *flags, str(elf)], capture_output=True,
                          text=True, check=True).stdout


def assert_matches_objdump(binutils: Binutils, elf: Path, aliases: bool) -> None:
    """Our disassembly of ``elf`` equals objdump's, whitespace aside, except that objdump's
    ``.4byte 0x...`` for an NFU word is our mnemonic for it."""
    theirs = [" ".join(line.split()) for line in _objdump(binutils, elf, aliases).splitlines()]
    ours = [" ".join(line.split()) for line in disassemble_file(elf, aliases).splitlines()]
    assert len(ours) == len(theirs)
    for t, o in zip(theirs, ours, strict=True):
        if t == o:
            continue
        m = re.match(r"^([0-9a-f]+): ([0-9a-f]{8}) \.4byte 0x[0-9a-f]+$", t)
        assert m, f"objdump: {t!r}\nours:    {o!r}"
        instr = decode(int(m.group(2), 16))
        assert instr is not None and instr.unit == "nfu", f"objdump: {t!r}\nours: {o!r}"
        assert o.startswith(f"{m.group(1)}: {m.group(2)} {instr.name}")
