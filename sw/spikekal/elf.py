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
from pathlib import Path

from spikekal.errors import UserError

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
    size: int | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"section kind {self.kind!r}: expected one of {KINDS}")
        if self.size is None:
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
    """What a loader needs from an executable: entry, memory contents, sections, symbols."""

    entry: int
    segments: list[tuple[int, bytes]]
    sections: list[Section]
    symbols: list[Symbol]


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
    """Write an ELF32 LE RISC-V executable (e_flags 0: no RVC, soft-float ABI) to ``path``."""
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
    symtab_idx, strtab_idx, shstrtab_idx = n + 1, n + 2, n + 3
    shdrs = [SHDR.pack(0, SHT_NULL, 0, 0, 0, 0, 0, 0, 0, 0)]
    for s, name in zip(sections, names):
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
    Path(path).write_bytes(bytes(out))


def _read_file(path) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc.strerror}") from None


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


def read_elf(path) -> ElfImage:
    """Parse an ELF32 LE RISC-V executable: entry, PT_LOAD contents, alloc sections, symbols."""
    raw = _read_file(path)
    header = _check_header(path, raw)
    (_, _, _, _, entry, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum,
     shstrndx) = header
    try:
        segments = []
        for i in range(phnum):
            p_type, p_offset, p_vaddr, _, p_filesz, p_memsz, _, _ = PHDR.unpack_from(
                raw, phoff + i * phentsize)
            if p_type != PT_LOAD or p_memsz == 0:
                continue
            data = raw[p_offset:p_offset + p_filesz]
            if len(data) != p_filesz:
                raise UserError(f"{path}: segment at {p_vaddr:#x} runs past the end of the file")
            segments.append((p_vaddr, data + bytes(p_memsz - p_filesz)))

        shdrs = [SHDR.unpack_from(raw, shoff + i * shentsize) for i in range(shnum)]
        shstr = b""
        if shdrs and shstrndx < len(shdrs):
            _, _, _, _, off, size, *_ = shdrs[shstrndx]
            shstr = raw[off:off + size]
        names = [_cstring(shstr, h[0]) for h in shdrs]
        sections = []
        for name, (_, sh_type, flags, addr, off, size, *_rest) in zip(names, shdrs):
            if not flags & SHF_ALLOC or sh_type == SHT_NULL:
                continue
            if sh_type == SHT_NOBITS:
                sections.append(Section(name, addr, b"", "bss", size))
            else:
                kind = "text" if flags & SHF_EXECINSTR else "data"
                sections.append(Section(name, addr, raw[off:off + size], kind, size))

        symbols = []
        for h in shdrs:
            if h[1] != SHT_SYMTAB:
                continue
            _, _, _, _, off, size, link, _, _, entsize = h
            strtab = raw[shdrs[link][4]:shdrs[link][4] + shdrs[link][5]]
            for k in range(1, size // (entsize or SYM.size)):
                st_name, value, sym_size, info, _, shndx = SYM.unpack_from(raw, off + k * entsize)
                if info & 0xF in (STT_SECTION, STT_FILE) or shndx == SHN_UNDEF:
                    continue
                binding = {v: k for k, v in STB.items()}.get(info >> 4, "global")
                kind = {v: k for k, v in STT.items()}.get(info & 0xF, "notype")
                section = None if shndx >= len(names) else names[shndx]
                symbols.append(Symbol(_cstring(strtab, st_name), value, sym_size, section,
                                      binding, kind))
    except (struct.error, IndexError):
        raise UserError(f"{path}: truncated or corrupt ELF headers") from None
    return ElfImage(entry, segments, sections, symbols)


def load_image(path, ram_base: int, ram_size: int) -> tuple[int, list[tuple[int, bytes]]]:
    """Entry and memory contents of an ELF or raw binary (loaded at ``ram_base``), checked
    to fit the RAM ``[ram_base, ram_base + ram_size)``."""
    raw = _read_file(path)
    ram_end = ram_base + ram_size
    if raw[:4] != ELF_MAGIC:
        if not raw:
            raise UserError(f"{path}: empty file, nothing to load")
        if len(raw) > ram_size:
            raise UserError(f"{path}: raw image of {len(raw)} bytes does not fit the "
                            f"{ram_size}-byte RAM at {ram_base:#010x}")
        return ram_base, [(ram_base, raw)]
    image = read_elf(path)
    for addr, data in image.segments:
        if addr < ram_base or addr + len(data) > ram_end:
            raise UserError(f"{path}: segment [{addr:#010x}, {addr + len(data):#010x}) lies "
                            f"outside the RAM [{ram_base:#010x}, {ram_end:#010x})")
    if not ram_base <= image.entry < ram_end:
        raise UserError(f"{path}: entry point {image.entry:#010x} lies outside the RAM "
                        f"[{ram_base:#010x}, {ram_end:#010x})")
    return image.entry, image.segments
