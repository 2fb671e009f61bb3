"""Section contents being assembled, and GNU's rules for their names, kinds and padding."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from spikekal.toolchain.asm.lexer import Statement
    from spikekal.toolchain.asm.symbols import FileScope

NOP = (0x00000013).to_bytes(4, "little")  # addi x0, x0, 0
C_NOP = (0x0001).to_bytes(2, "little")  # GNU pads a 2-byte remainder with c.nop even without C
# ELF's special section names: GNU allocates them (and their ``.name.*`` forms) without flags.
SPECIAL_PREFIXES = {".text": "text", ".data": "data", ".bss": "bss", ".rodata": "data"}
SPECIAL_NAMES = {".data1": "data", ".rodata1": "data"}


def default_align(name: str) -> int:
    """GNU starts ``.text`` at 4-byte alignment and every other section at 1."""
    return 4 if name == ".text" else 1


def _special_kind(name: str) -> str | None:
    if name in SPECIAL_NAMES:
        return SPECIAL_NAMES[name]
    for prefix, kind in SPECIAL_PREFIXES.items():
        if name == prefix or name.startswith(prefix + "."):
            return kind
    return None


def section_kind(name: str, flags: str = "", sh_type: str = "") -> str | None:
    """``text``, ``data`` or ``bss`` as GNU decides from name, flags and type; None when
    GNU would not allocate the section (no ``a`` flag and not a special name)."""
    special = _special_kind(name)
    if not flags:
        return special
    if "a" not in flags:
        return None
    if "x" in flags:
        return "text"
    nobits = sh_type.lstrip("@%") == "nobits" or (not sh_type and special == "bss")
    return "bss" if nobits else "data"


def output_name(name: str) -> str:
    """The linked section an input section goes to (GNU ld's default grouping)."""
    for prefix, out in ((".text", ".text"), (".rodata", ".rodata"), (".srodata", ".rodata"),
                        (".data", ".data"), (".sdata", ".data"), (".bss", ".bss"),
                        (".sbss", ".bss")):
        if name == prefix or name.startswith(prefix + "."):
            return out
    return name


def code_padding(count: int) -> bytes:
    """GNU's filler for ``count`` bytes of code alignment: a zero byte if odd, at most
    one 2-byte c.nop, then 4-byte nops (riscv_make_nops)."""
    out = bytearray()
    if count % 2:
        out.append(0)
    if (count - len(out)) % 4 == 2:
        out += C_NOP
    while len(out) < count:
        out += NOP
    return bytes(out)


@dataclass
class Chunk:
    """A piece of a section: fixed bytes, instructions or data whose values come later."""

    offset: int
    size: int
    stmt: Statement
    scope: FileScope
    data: bytes = b""
    ops: list = field(default_factory=list)
    values: list = field(default_factory=list)  # data directives: expression nodes
    width: int = 0
    branch: int | None = None  # number of a relaxable conditional branch in its file


@dataclass
class SectionBuffer:
    """One input section of one source file while it is assembled."""

    name: str
    kind: str
    file_index: int
    align: int = 1
    size: int = 0
    chunks: list[Chunk] = field(default_factory=list)

    @property
    def key(self) -> tuple[int, str]:
        return self.file_index, self.name
