"""Reading and writing ELF32 little-endian RISC-V executables with ``struct`` only.

``write_elf`` produces the file the assembler emits (one PT_LOAD per loadable
section, section headers, .symtab/.strtab/.shstrtab); ``read_elf`` and
``load_image`` give the disassembler and simulators what they need from our
files or GNU-linked ones, refusing anything the machine cannot run with a
``UserError``. Layout per the System V gABI and the RISC-V ELF psABI.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from spikekal.errors import UserError
from spikekal.files import read_bytes

ELF_MAGIC = b"\x7fELF"
ELFCLASS32, ELFCLASS64 = 1, 2
ELFDATA2LSB, ELFDATA2MSB = 1, 2
ET_EXEC = 2
EM_RISCV = 243

PT_LOAD = 1
PF_X, PF_W, PF_R = 1, 2, 4

SHT_NULL, SHT_PROGBITS, SHT_SYMTAB, SHT_STRTAB, SHT_NOBITS = 0, 1, 2, 3, 8
SHF_WRITE, SHF_ALLOC, SHF_EXECINSTR = 1, 2, 4
SHN_UNDEF, SHN_ABS = 0, 0xFFF1

STB = {"local": 0, "global": 1, "weak": 2}
STT = {"notype": 0, "object": 1, "func": 2}
STT_SECTION, STT_FILE = 3, 4

EHDR = struct.Struct("<16sHHIIIIIHHHHHH")  # 52 bytes
PHDR = struct.Struct("<IIIIIIII")  # 32 bytes
SHDR = struct.Struct("<IIIIIIIIII")  # 40 bytes
SYM = struct.Struct("<IIIBBH")  # 16 bytes

KINDS = ("text", "data", "bss")
_SECTION_FLAGS = {"text": SHF_ALLOC | SHF_EXECINSTR, "data": SHF_ALLOC | SHF_WRITE,
                  "bss": SHF_ALLOC | SHF_WRITE}
_SEGMENT_FLAGS = {"text": PF_R | PF_X, "data": PF_R | PF_W, "bss": PF_R | PF_W}


@dataclass
class Section:
    """A loadable section: its address, contents (empty for bss) and size in memory.

    ``size`` defaults to ``len(data)``; a ``bss`` section has no data, only a size.
    """

    name: str
    addr: int
    data: bytes
    kind: str
    size: int = -1                 # -1: len(data)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"section kind {self.kind!r}: expected one of {KINDS}")
        if self.size < 0:
            self.size = len(self.data)
        if self.kind == "bss" and self.data:
            raise ValueError(f"bss section {self.name!r} cannot carry data")
        if self.kind != "bss" and self.size != len(self.data):
            raise ValueError(f"section {self.name!r}: size {self.size} != {len(self.data)} bytes")


@dataclass
class Symbol:
    """A symbol table entry; ``section_name`` None means an absolute value (``.equ``)."""

    name: str
    value: int
    size: int
    section_name: str | None
    binding: str = "global"
    kind: str = "notype"


@dataclass
class ElfImage:
    """What a loader needs from an executable: entry, memory contents, sections, symbols.

    ``loads`` are the PT_LOAD segments as (address, file bytes, memory size); their
    memory contents (``segments``) are built only when asked for, after a loader has
    checked that they fit its RAM."""

    entry: int
    loads: list[tuple[int, bytes, int]]
    sections: list[Section]
    symbols: list[Symbol]

    @property
    def segments(self) -> list[tuple[int, bytes]]:
        """(address, contents) of each segment, the bytes past the file's part zero."""
        return [(addr, data + bytes(memsz - len(data))) for addr, data, memsz in self.loads]


class _StringTable:
    """An ELF string table being built: offset 0 is the empty string."""

    def __init__(self):
        self.data = bytearray(b"\0")
        self.offsets: dict[str, int] = {"": 0}

    def add(self, s: str) -> int:
        if s not in self.offsets:
            self.offsets[s] = len(self.data)
            self.data += s.encode() + b"\0"
        return self.offsets[s]


def _alignment(addr: int) -> int:
    """Largest power of two up to 4 that divides ``addr`` (the section's sh_addralign)."""
    for align in (4, 2):
        if addr % align == 0:
            return align
    return 1


def write_elf(path, entry: int, sections: list[Section], symbols: list[Symbol]) -> None:
    """Write an ELF32 LE RISC-V executable to ``path`` (whole or not at all)."""
    from spikekal.files import write_file

    write_file(path, elf_bytes(entry, sections, symbols))


def elf_bytes(entry: int, sections: list[Section], symbols: list[Symbol]) -> bytes:
    """An ELF32 LE RISC-V executable (e_flags 0: no RVC, soft-float ABI)."""
    loadable = [s for s in sections if s.size > 0 or s.data]
    shstr = _StringTable()
    strtab = _StringTable()
    index_of = {s.name: i + 1 for i, s in enumerate(sections)}

    # File layout: ELF header, program headers, section contents, tables, section headers.
    offset = EHDR.size + PHDR.size * len(loadable)
    blobs: list[tuple[int, bytes]] = []
    placed: dict[str, int] = {}
    for s in sections:
        offset += (s.addr - offset) % 4  # keep p_offset == p_vaddr (mod p_align)
        placed[s.name] = offset
        if s.kind != "bss":
            blobs.append((offset, bytes(s.data)))
            offset += len(s.data)

    ordered = ([y for y in symbols if y.binding == "local"]
               + [y for y in symbols if y.binding != "local"])
    symdata = bytearray(SYM.size)  # entry 0 is the null symbol
    for y in ordered:
        if y.binding not in STB or y.kind not in STT:
            raise ValueError(f"symbol {y.name!r}: binding {y.binding!r} / kind {y.kind!r}")
        if y.section_name is None:
            shndx = SHN_ABS
        elif y.section_name in index_of:
            shndx = index_of[y.section_name]
        else:
            raise ValueError(f"symbol {y.name!r} names unknown section {y.section_name!r}")
        info = STB[y.binding] << 4 | STT[y.kind]
        symdata += SYM.pack(strtab.add(y.name), y.value & 0xFFFFFFFF, y.size, info, 0, shndx)
    first_global = 1 + sum(1 for y in ordered if y.binding == "local")

    names = [shstr.add(s.name) for s in sections]
    symtab_name, strtab_name, shstrtab_name = (shstr.add(n) for n in (".symtab", ".strtab",
                                                                       ".shstrtab"))
    offset += (-offset) % 4
    symtab_off = offset
    offset += len(symdata)
    strtab_off = offset
    offset += len(strtab.data)
    shstrtab_off = offset
    offset += len(shstr.data)
    offset += (-offset) % 4
    shoff = offset

    n = len(sections)
    _symtab_idx, strtab_idx, shstrtab_idx = n + 1, n + 2, n + 3
    shdrs = [SHDR.pack(0, SHT_NULL, 0, 0, 0, 0, 0, 0, 0, 0)]
    for s, name in zip(sections, names, strict=True):
        sh_type = SHT_NOBITS if s.kind == "bss" else SHT_PROGBITS
        shdrs.append(SHDR.pack(name, sh_type, _SECTION_FLAGS[s.kind], s.addr, placed[s.name],
                               s.size, 0, 0, _alignment(s.addr), 0))
    shdrs.append(SHDR.pack(symtab_name, SHT_SYMTAB, 0, 0, symtab_off, len(symdata),
                           strtab_idx, first_global, 4, SYM.size))
    shdrs.append(SHDR.pack(strtab_name, SHT_STRTAB, 0, 0, strtab_off, len(strtab.data),
                           0, 0, 1, 0))
    shdrs.append(SHDR.pack(shstrtab_name, SHT_STRTAB, 0, 0, shstrtab_off, len(shstr.data),
                           0, 0, 1, 0))

    phdrs = b"".join(
        PHDR.pack(PT_LOAD, placed[s.name], s.addr, s.addr,
                  0 if s.kind == "bss" else len(s.data), s.size, _SEGMENT_FLAGS[s.kind], 4)
        for s in loadable)
    ident = ELF_MAGIC + bytes([ELFCLASS32, ELFDATA2LSB, 1, 0]) + bytes(8)
    header = EHDR.pack(ident, ET_EXEC, EM_RISCV, 1, entry, EHDR.size if loadable else 0,
                       shoff, 0, EHDR.size, PHDR.size, len(loadable), SHDR.size,
                       len(shdrs), shstrtab_idx)

    out = bytearray(shoff + SHDR.size * len(shdrs))
    out[0:len(header)] = header
    out[EHDR.size:EHDR.size + len(phdrs)] = phdrs
    for off, blob in blobs:
        out[off:off + len(blob)] = blob
    out[symtab_off:symtab_off + len(symdata)] = symdata
    out[strtab_off:strtab_off + len(strtab.data)] = strtab.data
    out[shstrtab_off:shstrtab_off + len(shstr.data)] = shstr.data
    out[shoff:] = b"".join(shdrs)
    return bytes(out)


def _check_header(path, raw: bytes) -> tuple:
    """The unpacked ELF header, or a UserError saying why this machine cannot run the file."""
    if raw[:4] != ELF_MAGIC:
        raise UserError(f"{path}: not an ELF file (no \\x7fELF magic)")
    if len(raw) < EHDR.size:
        raise UserError(f"{path}: truncated ELF header ({len(raw)} bytes)")
    if raw[4] == ELFCLASS64:
        raise UserError(f"{path}: 64-bit ELF (ELFCLASS64); this machine runs ELF32 (RV32)")
    if raw[4] != ELFCLASS32:
        raise UserError(f"{path}: unknown ELF class {raw[4]}")
    if raw[5] == ELFDATA2MSB:
        raise UserError(f"{path}: big-endian ELF; RISC-V executables are little-endian")
    if raw[5] != ELFDATA2LSB:
        raise UserError(f"{path}: unknown ELF data encoding {raw[5]}")
    header = EHDR.unpack_from(raw, 0)
    e_type, e_machine = header[1], header[2]
    if e_machine != EM_RISCV:
        raise UserError(f"{path}: ELF machine {e_machine} is not RISC-V (EM_RISCV = {EM_RISCV})")
    if e_type != ET_EXEC:
        raise UserError(f"{path}: ELF type {e_type} is not an executable (ET_EXEC = {ET_EXEC});"
                        " link it first")
    return header


def _cstring(table: bytes, offset: int) -> str:
    end = table.find(b"\0", offset)
    return table[offset:end if end >= 0 else len(table)].decode("utf-8", "replace")


def read_elf(path, raw: bytes | None = None) -> ElfImage:
    """Parse an ELF32 LE RISC-V executable: entry, PT_LOAD contents, alloc sections,
    symbols. ``raw``: the file's bytes when already read. Every header is checked
    against the file, so a corrupt file is a ``UserError``, never a wrong image."""
    raw = read_bytes(path) if raw is None else raw
    header = _check_header(path, raw)
    (_, _, _, _, entry, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum,
     shstrndx) = header
    table = _Table(path, raw)
    loads = []
    for p_type, p_offset, p_vaddr, _, p_filesz, p_memsz, _, _ in table.entries(
            "program header", phoff, phnum, phentsize, PHDR):
        if p_type != PT_LOAD or p_memsz == 0:
            continue
        where = f"segment at {p_vaddr:#x}"
        if p_filesz > p_memsz:
            raise UserError(f"{path}: {where}: file size {p_filesz} is larger than its memory "
                            f"size {p_memsz} (corrupt program header)")
        if p_vaddr + p_memsz > 1 << 32:
            raise UserError(f"{path}: {where}: {p_memsz} bytes run past the 32-bit address space")
        loads.append((p_vaddr, table.bytes(where, p_offset, p_filesz), p_memsz))

    shdrs = table.entries("section header", shoff, shnum, shentsize, SHDR)
    shstr = b""
    if shdrs and shstrndx != SHN_UNDEF:
        if shstrndx >= len(shdrs):
            raise UserError(f"{path}: section-name table index {shstrndx} is past the "
                            f"{len(shdrs)} section headers")
        shstr = table.bytes("section-name table", shdrs[shstrndx][4], shdrs[shstrndx][5])
    names = [_cstring(shstr, h[0]) for h in shdrs]
    sections = []
    for name, (_, sh_type, flags, addr, off, size, *_rest) in zip(names, shdrs, strict=True):
        if not flags & SHF_ALLOC or sh_type == SHT_NULL:
            continue
        if addr + size > 1 << 32:
            raise UserError(f"{path}: section {name} at {addr:#x}: {size} bytes run past the "
                            "32-bit address space")
        if sh_type == SHT_NOBITS:
            sections.append(Section(name, addr, b"", "bss", size))
        else:
            kind = "text" if flags & SHF_EXECINSTR else "data"
            sections.append(Section(name, addr, table.bytes(f"section {name}", off, size),
                                    kind, size))
    symbols = []
    for h in shdrs:
        if h[1] == SHT_SYMTAB:
            symbols += _symbols(table, h, shdrs, names)
    return ElfImage(entry, loads, sections, symbols)


class _Table:
    """Bounds-checked views of an ELF file's bytes: a corrupt offset is a UserError."""

    def __init__(self, path, raw: bytes):
        self.path, self.raw = path, raw

    def bytes(self, what: str, offset: int, size: int) -> bytes:
        if offset + size > len(self.raw):
            raise UserError(f"{self.path}: {what} ({size} bytes at offset {offset:#x}) runs "
                            f"past the end of the {len(self.raw)}-byte file")
        return self.raw[offset:offset + size]

    def entries(self, what: str, offset: int, count: int, entsize: int, layout) -> list:
        if count == 0:
            return []
        if entsize != layout.size:
            raise UserError(f"{self.path}: {what} size {entsize}, expected {layout.size} "
                            "(corrupt ELF header)")
        data = self.bytes(f"{count} {what}s", offset, count * entsize)
        return [layout.unpack_from(data, i * entsize) for i in range(count)]


def _symbols(table: _Table, symtab, shdrs, names) -> list[Symbol]:
    _, _, _, _, off, size, link, _, _, entsize = symtab
    if link >= len(shdrs):
        raise UserError(f"{table.path}: symbol table links to section {link}, past the "
                        f"{len(shdrs)} section headers")
    strtab = table.bytes("symbol-name table", shdrs[link][4], shdrs[link][5])
    bindings = {v: k for k, v in STB.items()}
    kinds = {v: k for k, v in STT.items()}
    symbols = []
    for st_name, value, sym_size, info, _, shndx in table.entries(
            "symbol", off, size // (entsize or SYM.size), entsize, SYM)[1:]:
        if info & 0xF in (STT_SECTION, STT_FILE) or shndx == SHN_UNDEF:
            continue
        section = None if shndx >= len(names) else names[shndx]
        symbols.append(Symbol(_cstring(strtab, st_name), value, sym_size, section,
                              bindings.get(info >> 4, "global"), kinds.get(info & 0xF, "notype")))
    return symbols


def load_image(path, ram_base: int, ram_size: int, raw: bool = False
               ) -> tuple[int, list[tuple[int, bytes]]]:
    """Entry and memory contents of an ELF, or with ``raw`` of a raw binary loaded at
    ``ram_base``, checked to fit the RAM ``[ram_base, ram_base + ram_size)``."""
    data = read_bytes(path)
    ram_end = ram_base + ram_size
    if not data:
        raise UserError(f"{path}: empty file, nothing to load")
    if raw:
        if len(data) > ram_size:
            raise UserError(f"{path}: raw image of {len(data)} bytes does not fit the "
                            f"{ram_size}-byte RAM at {ram_base:#010x}")
        return ram_base, [(ram_base, data)]
    if data[:4] != ELF_MAGIC:
        raise UserError(f"{path}: not an ELF file (no \\x7fELF magic); give --raw to load "
                        f"it as a raw binary image at {ram_base:#010x}")
    image = read_elf(path, data)
    for addr, _, memsz in image.loads:
        if addr < ram_base or addr + memsz > ram_end:
            raise UserError(f"{path}: segment [{addr:#010x}, {addr + memsz:#010x}) lies "
                            f"outside the RAM [{ram_base:#010x}, {ram_end:#010x})")
    if not ram_base <= image.entry < ram_end:
        raise UserError(f"{path}: entry point {image.entry:#010x} lies outside the RAM "
                        f"[{ram_base:#010x}, {ram_end:#010x})")
    return image.entry, image.segments
