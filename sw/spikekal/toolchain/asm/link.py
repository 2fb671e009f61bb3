"""The link step: place sections in the memory map and build the finished LinkedProgram.

Input sections are grouped as GNU ld does by default (``.text*`` into ``.text``,
``.rodata*``, ``.data*``/``.sdata*``, ``.bss*``/``.sbss*``), each file's piece at
its own alignment, in the order text, read-only data, data, bss, starting at
``text_base`` (RAM start, 0x8000_0000). The entry is ``_start`` if defined.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from spikekal.toolchain.asm.diagnostics import Diagnostic, SourceError
from spikekal.toolchain.asm.expr import Unresolved
from spikekal.toolchain.asm.sections import SectionBuffer, output_name
from spikekal.toolchain.asm.symbols import display_name
from spikekal.toolchain.elf import Section, Symbol
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE

_RANK = {".text": 0, ".rodata": 2, ".data": 4, ".bss": 5}
_KIND_RANK = {"text": 1, "data": 3, "bss": 6}


@dataclass
class OutputSection:
    """A linked section: name, kind, address and the input pieces in it."""

    name: str
    kind: str
    addr: int = 0
    size: int = 0
    pieces: list[SectionBuffer] = field(default_factory=list)

    @property
    def align(self) -> int:
        return max(p.align for p in self.pieces)


@dataclass
class ListingRow:
    """One source statement with the address and bytes it produced."""

    file: str
    line: int
    source: str
    addr: int
    data: bytes
    size: int


def _align_up(value: int, boundary: int) -> int:
    return value + (-value % boundary)


def link(buffers: list[SectionBuffer], text_base: int, ram_size: int | None, diags):
    """Addresses of every input section and the output sections, in memory order."""
    outputs: dict[str, OutputSection] = {}
    for buf in buffers:
        name = output_name(buf.name)
        outputs.setdefault(name, OutputSection(name, buf.kind)).pieces.append(buf)
    ordered = sorted(outputs.values(), key=lambda o: _RANK.get(o.name, _KIND_RANK[o.kind]))
    for out in ordered:  # link.ld: KEEP(*(.text.start)) comes first
        out.pieces.sort(key=lambda p: p.name != ".text.start")
    bases: dict[tuple, int] = {}
    addr = text_base
    for out in ordered:
        addr = out.addr = _align_up(addr, out.align)
        for piece in out.pieces:
            addr = _align_up(addr, piece.align)
            bases[piece.key] = addr
            addr += piece.size
        out.size = addr - out.addr
    if ram_size is not None and (text_base < RAM_BASE or addr > RAM_BASE + ram_size):
        diags.program_error(f"program occupies {text_base:#x}..{addr:#x}, outside RAM "
                            f"{RAM_BASE:#x}..{RAM_BASE + ram_size:#x} ({ram_size // 1024} KiB)")
    return bases, ordered


def linker_symbols(outputs: list[OutputSection], ram_size: int | None) -> dict[str, int]:
    """The symbols firmware/spikekal/firmware/link.ld defines, for start-up code assembled here."""
    end = max((o.addr + o.size for o in outputs), default=RAM_BASE)
    bss = next((o for o in outputs if o.name == ".bss"), None)
    start = bss.addr if bss else end
    return {"__bss_start": start, "__bss_end": bss.addr + bss.size if bss else end,
            "__stack_top": RAM_BASE + (ram_size if ram_size is not None else DEFAULT_RAM_SIZE)}


@dataclass
class LinkedProgram:
    """An assembled, linked program: what ``spikekal.toolchain.elf.write_elf`` takes, plus a
    listing."""

    sections: list[Section]
    symbols: list[Symbol]
    entry: int
    listing: list[ListingRow]
    warnings: list[Diagnostic]

    def image(self) -> tuple[int, bytes]:
        """(start address, bytes) of the loadable contents, gaps zero-filled, no bss."""
        loaded = [s for s in self.sections if s.kind != "bss" and s.size]
        if not loaded:
            return (self.sections[0].addr if self.sections else RAM_BASE), b""
        start = min(s.addr for s in loaded)
        out = bytearray()
        for s in sorted(loaded, key=lambda s: s.addr):
            out += bytes(s.addr - start - len(out))
            out += s.data
        return start, bytes(out)

    @staticmethod
    def build(fix, outputs: list[OutputSection], contents: dict, rows: list,
              text_base: int) -> LinkedProgram:
        """Collect sections, symbols, entry and listing once pass 2 (``fix``) is done."""
        sections = []
        section_of = {}
        for out in outputs:
            for piece in out.pieces:
                section_of[piece.key] = out.name
            if out.size == 0 and not _has_symbols(fix, out):
                continue
            data = bytearray()
            if out.kind != "bss":
                for piece in out.pieces:
                    data += bytes(fix.bases[piece.key] - out.addr - len(data))
                    data += contents[piece.key]
            sections.append(Section(out.name, out.addr, bytes(data), out.kind, out.size))
        symbols = _symbols(fix, section_of)
        entry = _entry(fix, text_base)
        listing = [_row(fix, contents, *row) for row in rows]
        return LinkedProgram(sections, symbols, entry, listing, fix.diags.warnings)


def _has_symbols(fix, out: OutputSection) -> bool:
    keys = {p.key for p in out.pieces}
    return any(sym.value is not None and sym.value[1] in keys
               for scope in fix.symtab.scopes for sym in scope.symbols.values())


def _symbols(fix, section_of: dict) -> list[Symbol]:
    """ELF symbols for every named symbol (not ``.L`` locals), values absolute."""
    symbols = []
    for scope in fix.symtab.scopes:
        for name, sym in scope.symbols.items():
            if name.startswith(".L") or (name in scope.declared_weak
                                          and fix.symtab.exported.get(name) is not sym):
                continue  # internal labels; a weak definition a strong one replaced
            try:
                value = fix.symtab.value(scope, name, sym.col, fix.deferred_env)
                size = 0
                if name in scope.sizes:
                    node, dot, _stmt = scope.sizes[name]
                    size = fix.value(node, fix.env(scope, None, fix.absolute(dot)))
            except SourceError as exc:
                fix.diags.error_at(sym.stmt, exc.col, exc.message)
                continue
            except Unresolved as exc:  # an undefined name inside a .equ
                fix.diags.error_at(sym.stmt, exc.col,
                                   f"undefined symbol '{display_name(exc.name)}'")
                continue
            binding = ("local" if name in scope.declared_local or name not in
                       scope.declared_global else "weak" if name in scope.declared_weak
                       else "global")
            section = section_of[value[1]] if value[1] is not None else None
            symbols.append(Symbol(name, fix.absolute(value)[0] & 0xFFFFFFFF, size & 0xFFFFFFFF,
                                  section, binding, scope.types.get(name, "notype")))
    return symbols


def _entry(fix, text_base: int) -> int:
    start = fix.symtab.exported.get("_start")
    if start is None:
        start = next((s.symbols["_start"] for s in fix.symtab.scopes if "_start" in s.symbols),
                     None)
    if start is None or start.value is None:
        return text_base
    return fix.absolute(start.value)[0]


def _row(fix, contents, file, line, source, buf, start, end) -> ListingRow:
    addr = fix.bases[buf.key] + start
    data = contents[buf.key][start:end] if buf.kind != "bss" else b""
    return ListingRow(file, line, source, addr, data, end - start)
