"""The RV32IM + Zicsr + NFU disassembler, in GNU objdump's output style.

Instructions are decoded with ``spikekal.isa.table.decode`` and printed from the
table's operand lists, so custom (NFU) rows need nothing here. The default style
reproduces ``riscv64-unknown-elf-objdump -d`` (binutils 2.40) including its
pseudo-instruction aliases and its ``# addr <sym>`` notes after lui/auipc pairs;
``-M no-aliases`` gives the canonical forms. ``--asm`` prints re-assemblable source.
"""
from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

from spikekal.toolchain.elf import ELF_MAGIC, Symbol, read_elf
from spikekal.errors import UserError
from spikekal.files import read_bytes
from spikekal.isa.encoding import imm_b, imm_i, imm_j, imm_s, imm_u
from spikekal.isa.table import ABI_NAMES, CSRS, OP_AUIPC, OP_LUI, decode

CSR_NAMES = {number: name for name, number in CSRS.items()}
# CSRs with an ``rdNAME rd`` pseudo-instruction (unprivileged spec, Zicntr).
RD_PSEUDO_CSRS = ("cycle", "cycleh", "instret", "instreth")
FENCE_SETS = "iorw"
GP, TP = ABI_NAMES.index("gp"), ABI_NAMES.index("tp")


@dataclass(frozen=True)
class _Sym:
    value: int
    name: str
    section: str | None
    rank: tuple


def _rank(sym: Symbol, section_order: dict) -> tuple:
    """objdump's order among symbols at one address (objdump.c compare_symbols): by section,
    then functions, objects, globals before locals, file-like and dotted names last, name."""
    file_like = len(sym.name) > 2 and sym.name[-2:] in (".o", ".a")
    return (section_order.get(sym.section_name, len(section_order)), sym.kind != "func",
            sym.kind != "object", sym.binding == "local", sym.binding != "global", file_like,
            sym.name.startswith("."), sym.name)


class SymbolMap:
    """Address -> ``<sym+off>`` naming exactly as objdump chooses symbols."""

    def __init__(self, symbols: list[Symbol] | None, sections: Sequence[str] = ()):
        valid = [s for s in symbols or () if s.name and not s.name.startswith("$")]
        order = {name: i for i, name in enumerate(sections)}
        self.syms = sorted((_Sym(s.value, s.name, s.section_name, _rank(s, order))
                            for s in valid),
                           key=lambda s: (s.value, s.rank))
        self.values = [s.value for s in self.syms]
        self.gp = next((s.value for s in valid if s.name == "__global_pointer$"), None)

    def at(self, addr: int, section: str | None = None) -> _Sym | None:
        """The symbol objdump names ``addr`` after: the nearest at or below it (the lowest
        symbol if none is below), preferring one in ``section`` among equal values."""
        if not self.syms:
            return None
        i = bisect.bisect_right(self.values, addr)
        value = self.values[i - 1] if i else self.values[0]
        lo = bisect.bisect_left(self.values, value)
        hi = bisect.bisect_right(self.values, value)
        group = self.syms[lo:hi]
        return next((s for s in group if s.section == section), group[0])

    def describe(self, addr: int, section: str | None = None) -> str:
        """``80000010 <main+0x8>`` (or just the hex address when there are no symbols)."""
        sym = self.at(addr, section)
        if sym is None:
            return f"{addr:x}"
        off = addr - sym.value
        suffix = "" if off == 0 else (f"+{off:#x}" if off > 0 else f"-{-off:#x}")
        return f"{addr:x} <{sym.name}{suffix}>"

    def section_start(self, addr: int, section: str) -> str:
        """The label objdump prints at the start of a section with no symbol there: the
        first symbol of the section (``name-0x..``), or else the section's name."""
        later = [s for s in self.syms if s.section == section and s.value > addr]
        return f"{later[0].name}-{later[0].value - addr:#x}" if later else section

    def labels(self, section: str) -> dict[int, str]:
        """Address -> the one label objdump prints there, for symbols of ``section``."""
        out: dict[int, str] = {}
        for s in self.syms:
            if s.section == section and s.value not in out:
                named = self.at(s.value, section)
                assert named is not None, "s itself is there"
                out[s.value] = named.name
        return out


def _reg(n: int) -> str:
    return ABI_NAMES[n]


def _csr(n: int) -> str:
    return CSR_NAMES.get(n, f"{n:#x}")


def _fence_set(bits: int) -> str:
    return "".join(c for i, c in enumerate(FENCE_SETS) if bits >> (3 - i) & 1) or "unknown"


class Disassembler:
    """Stateful objdump-style printer: remembers lui/auipc results per register, as
    objdump does, to annotate the addi/load/store/jalr that uses them."""

    def __init__(self, symbols: list[Symbol] | SymbolMap | None = None, aliases: bool = True,
                 section: str | None = None):
        self.symbols = symbols if isinstance(symbols, SymbolMap) else SymbolMap(symbols)
        self.aliases = aliases
        self.section = section
        self.hi: list[int | None] = [None] * 32
        # Source mode (``--asm``): address -> label for branch targets, and no notes.
        self.labels: dict[int, str] | None = None

    def _target(self, addr: int) -> str:
        addr &= 0xFFFFFFFF
        if self.labels is not None:
            return self.labels[addr]
        return self.symbols.describe(addr, self.section)

    def _note(self, base: int, offset: int) -> int | None:
        """The address objdump notes for ``offset(base)``, consuming a remembered hi part."""
        hi = self.hi[base]
        if hi is not None:
            addr = (hi if base else 0) + offset
            self.hi[base] = None
        elif base == GP and self.symbols.gp is not None:
            addr = self.symbols.gp + offset
        elif base in (TP, 0):
            addr = offset
        else:
            return None
        return addr & 0xFFFFFFFF

    def _operand(self, kind: str, instr, word: int, pc: int) -> str:
        rd, rs1, rs2 = word >> 7 & 31, word >> 15 & 31, word >> 20 & 31
        if kind == "rd":
            return _reg(rd)
        if kind == "rs1":
            return _reg(rs1)
        if kind == "rs2":
            return _reg(rs2)
        if kind == "imm":
            return str(imm_i(word))
        if kind == "shamt":
            return f"{rs2:#x}"
        if kind == "mem":
            return f"{imm_s(word) if instr.fmt == 'S' else imm_i(word)}({_reg(rs1)})"
        if kind == "btarget":
            return self._target(pc + imm_b(word))
        if kind == "jtarget":
            return self._target(pc + imm_j(word))
        if kind == "uimm":
            return f"{imm_u(word):#x}"
        if kind == "csr":
            return _csr(word >> 20)
        if kind == "zimm":
            return str(rs1)
        if kind == "pred":
            return _fence_set(word >> 24 & 0xF)
        if kind == "succ":
            return _fence_set(word >> 20 & 0xF)
        raise ValueError(f"operand kind {kind!r} of {instr.name!r} has no printer")

    def _alias(self, instr, word: int, pc: int) -> tuple[str, list[str]] | None:
        """objdump's default pseudo-instruction for this word, or None (print canonically)."""
        name = instr.name
        rd, rs1, rs2 = word >> 7 & 31, word >> 15 & 31, word >> 20 & 31
        imm = imm_i(word)
        csr = word >> 20
        r = _reg
        if name == "addi":
            if rd == rs1 == imm == 0:
                return "nop", []
            if rs1 == 0:
                return "li", [r(rd), str(imm)]
            if imm == 0:
                return "mv", [r(rd), r(rs1)]
            return "add", [r(rd), r(rs1), str(imm)]
        if name == "andi":
            return ("zext.b", [r(rd), r(rs1)]) if imm == 255 else ("and", [r(rd), r(rs1), str(imm)])
        if name == "ori":
            return "or", [r(rd), r(rs1), str(imm)]
        if name == "xori":
            return ("not", [r(rd), r(rs1)]) if imm == -1 else ("xor", [r(rd), r(rs1), str(imm)])
        if name == "sltiu" and imm == 1:
            return "seqz", [r(rd), r(rs1)]
        if name in ("slli", "srli", "srai"):
            return name[:-1], [r(rd), r(rs1), f"{rs2:#x}"]
        if name == "sub" and rs1 == 0:
            return "neg", [r(rd), r(rs2)]
        if name == "slt" and rs2 == 0:
            return "sltz", [r(rd), r(rs1)]
        if name == "slt" and rs1 == 0:
            return "sgtz", [r(rd), r(rs2)]
        if name == "sltu" and rs1 == 0:
            return "snez", [r(rd), r(rs2)]
        if name == "jal" and rd in (0, 1):
            return ("j" if rd == 0 else "jal"), [self._target(pc + imm_j(word))]
        if name == "jalr" and rd in (0, 1):
            if rd == 0 and rs1 == 1 and imm == 0:
                return "ret", []
            mnemonic = "jr" if rd == 0 else "jalr"
            return mnemonic, [r(rs1) if imm == 0 else f"{imm}({r(rs1)})"]
        if name == "jalr" and imm == 0:
            return "jalr", [r(rd), r(rs1)]
        if instr.unit == "branch":
            target = self._target(pc + imm_b(word))
            zero_forms = {"beq": ("beqz", None), "bne": ("bnez", None), "blt": ("bltz", "bgtz"),
                          "bge": ("bgez", "blez")}
            if name in zero_forms:
                with_rs2_zero, with_rs1_zero = zero_forms[name]
                checks = [(rs2 == 0, with_rs2_zero, rs1), (rs1 == 0, with_rs1_zero, rs2)]
                if name == "bge":
                    checks.reverse()
                for hit, zero_form, reg in checks:
                    if hit and zero_form:
                        return zero_form, [r(reg), target]
            return None
        if name == "csrrs" and rs1 == 0:
            if _csr(csr) in RD_PSEUDO_CSRS:
                return "rd" + _csr(csr), [r(rd)]
            return "csrr", [r(rd), _csr(csr)]
        if name in ("csrrw", "csrrs", "csrrc") and rd == 0:
            return "csr" + name[4], [_csr(csr), r(rs1)]
        if name in ("csrrwi", "csrrsi", "csrrci"):
            if rd == 0:
                return "csr" + name[4], [_csr(csr), str(rs1)]
            return name[:-1], [r(rd), _csr(csr), str(rs1)]
        if name == "fence" and word >> 20 & 0xFF == 0xFF:
            return "fence", []
        return None

    def _notes_address(self, instr, mnemonic: str, word: int) -> bool:
        """Whether objdump's operand string for this form looks up an address (it does for
        loads, stores, jalr but ``ret``, and addi printed with its immediate and rs1 != 0)."""
        if instr.unit in ("load", "store"):
            return True
        if instr.name == "jalr":
            return mnemonic != "ret"
        if instr.name == "addi":
            return word >> 15 & 31 != 0 and mnemonic in ("addi", "add")
        return False

    def text(self, word: int, pc: int) -> str:
        """``mnemonic<TAB>operands[ # note]`` for the 32-bit ``word`` at ``pc``."""
        instr = decode(word)
        if instr is None:
            return f".4byte\t{word:#x}"
        form = self._alias(instr, word, pc) if self.aliases else None
        if form is None and instr.name == "jalr":  # objdump writes jalr's address as imm(rs1)
            form = "jalr", [_reg(word >> 7 & 31), f"{imm_i(word)}({_reg(word >> 15 & 31)})"]
        if form is None:
            form = instr.name, [self._operand(k, instr, word, pc) for k in instr.operands]
        mnemonic, operands = form
        note = None
        if self._notes_address(instr, mnemonic, word):
            offset = imm_s(word) if instr.fmt == "S" else imm_i(word)
            note = self._note(word >> 15 & 31, offset)
        rd = word >> 7 & 31
        if instr.opcode == OP_LUI:
            self.hi[rd] = imm_u(word) << 12 & 0xFFFFFFFF
        elif instr.opcode == OP_AUIPC:
            self.hi[rd] = pc + (imm_u(word) << 12) & 0xFFFFFFFF
        out = f"{mnemonic}\t{','.join(operands)}" if operands else mnemonic
        if note is not None and self.labels is None:
            out += " # " + self._target(note)
        return out


def disassemble_word(word: int, pc: int, symbols: list[Symbol] | None = None,
                     aliases: bool = True) -> str:
    """One instruction word as objdump would print it (without address and bytes)."""
    return Disassembler(symbols, aliases).text(word & 0xFFFFFFFF, pc)


def _bytes_column(value: int, size: int) -> str:
    """objdump's raw-bytes column: the value in hex, padded as for an 8-octet line."""
    return f"{value:0{2 * size}x} " + " " * ((8 - size) // size * (2 * size + 1))


def _address_width(end: int) -> int:
    """objdump's address column width: 8 hex digits less the leading zeros of the section's
    end address, less one and rounded down to a multiple of 4 (objdump.c's rule)."""
    zeros = 8 - len(f"{end:x}")
    return 8 - ((zeros - 1) & -4 if zeros > 0 else 0)


def _regions(section: str, addr: int, size: int, symbols: list[Symbol]) -> list[tuple[int, str]]:
    """(start, 'code' | 'data') from the ``$x``/``$d`` mapping symbols GNU as emits."""
    marks = sorted((s.value, "data" if s.name.startswith("$d") else "code") for s in symbols
                   if s.section_name == section and s.name[:2] in ("$x", "$d")
                   and addr <= s.value < addr + size)
    return marks if marks and marks[0][0] == addr else [(addr, "code")] + marks


# objdump prints "..." for a run of at least SKIP_ZEROES zero bytes, or for fewer than
# SKIP_ZEROES_AT_END up to the next symbol; runs followed by more code skip whole words.
SKIP_ZEROES, SKIP_ZEROES_AT_END = 8, 3


def _next_after(addresses: list[int], pc: int, end: int) -> int:
    """The first of the sorted ``addresses`` past ``pc``, else ``end``."""
    i = bisect.bisect_right(addresses, pc)
    return min(addresses[i], end) if i < len(addresses) else end


def _zero_run(data: bytes, pos: int, stop: int) -> int:
    """Number of zero bytes from ``pos`` up to (not past) ``stop``."""
    end = pos
    while end < stop and data[end] == 0:
        end += 1
    return end - pos


def disassemble_section(name: str, addr: int, data: bytes, symbols: list[Symbol],
                        aliases: bool = True, dis: Disassembler | None = None) -> list[str]:
    """The objdump -d lines for one executable section (labels, then one line per unit)."""
    dis = dis or Disassembler(symbols, aliases)
    dis.section = name
    labels = dis.symbols.labels(name)
    regions = _regions(name, addr, len(data), symbols)
    end = addr + len(data)
    # sorted addresses, looked up by bisection: time linear in the section, whatever
    # the number of labels and mapping symbols
    label_at = sorted(labels)
    region_at = [a for a, _ in regions]
    width = _address_width(end)
    lines = []
    pos = 0
    while pos < len(data):
        pc = addr + pos
        if pc in labels:
            lines += ["", f"{pc:08x} <{labels[pc]}>:"]
        elif pos == 0:
            lines += ["", f"{pc:08x} <{dis.symbols.section_start(pc, name)}>:"]
        next_label = _next_after(label_at, pc, end)
        stop = next_label - addr
        zeros = _zero_run(data, pos, stop)
        if zeros >= SKIP_ZEROES or (pos + zeros == stop and 0 < zeros < SKIP_ZEROES_AT_END):
            lines.append("\t...")
            pos += zeros if pos + zeros == stop else zeros & ~3
            continue
        kind = regions[bisect.bisect_right(region_at, pc) - 1][1]
        limit = min(next_label, _next_after(region_at, pc, end)) - pc
        if kind == "data":
            size = 4 if limit >= 4 else 2 if limit >= 2 else 1
            value = int.from_bytes(data[pos:pos + size], "little")
            directive = {4: ".word", 2: ".short", 1: ".byte"}[size]
            body = f"{directive}\t{value:#0{2 + 2 * size}x}"
        else:
            half = int.from_bytes(data[pos:pos + 2], "little")
            if half & 3 == 3 and pos + 4 <= len(data):
                size, value = 4, int.from_bytes(data[pos:pos + 4], "little")
                body = dis.text(value, pc)
            elif pos + 2 <= len(data):
                size, value = 2, half
                body = f".2byte\t{value:#x}"
            else:
                size, value = 1, data[pos]
                body = f".byte\t{value:#04x}"
        lines.append(f"{pc:{width}x}:\t{_bytes_column(value, size)}\t{body}")
        pos += size
    return lines


def disassemble_file(path, aliases: bool = True, raw: bool = False,
                     base: int = 0x8000_0000) -> str:
    """The full ``objdump -d`` text for an ELF (or a raw binary loaded at ``base``)."""
    data = read_bytes(path)
    if raw:
        if base + len(data) > 1 << 32:
            raise UserError(f"--base {base:#x}: the {len(data)}-byte image would run past the "
                            "32-bit address space")
        body = disassemble_section(".data", base, data, [], aliases)
        return "\n".join([f"\n{path}:     file format binary\n\n", "Disassembly of section .data:",
                          *body]) + "\n"
    if data[:4] != ELF_MAGIC:
        raise UserError(f"{path}: not an ELF file; pass --raw to disassemble a raw binary")
    image = read_elf(path, data)
    dis = Disassembler(SymbolMap(image.symbols, [s.name for s in image.sections]), aliases)
    out = [f"\n{path}:     file format elf32-littleriscv\n"]
    for section in image.sections:
        if section.kind != "text" or not section.data:
            continue
        out += ["", f"Disassembly of section {section.name}:"]
        out += disassemble_section(section.name, section.addr, section.data, image.symbols,
                                   aliases, dis)
    return "\n".join(out) + "\n"


def _target_of(word: int, pc: int) -> int | None:
    """The pc-relative target of a branch or jal word, else None."""
    instr = decode(word)
    if instr is not None and "btarget" in instr.operands:
        return pc + imm_b(word) & 0xFFFFFFFF
    if instr is not None and "jtarget" in instr.operands:
        return pc + imm_j(word) & 0xFFFFFFFF
    return None


def _words(section) -> list[tuple[int, int]]:
    """(address, word) of each aligned 32-bit word of a section."""
    data = section.data
    return [(section.addr + i, int.from_bytes(data[i:i + 4], "little"))
            for i in range(0, len(data) - 3, 4)]


def _alignment_directive(prev_end: int | None, addr: int) -> list[str]:
    """The smallest ``.balign A`` that moves a section from the end of the one before it to
    ``addr`` (nothing when they touch); more would pad the section and change its size."""
    if prev_end is None or prev_end == addr:
        return []
    align = next((a for a in (2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096)
                  if -(-prev_end // a) * a == addr), None)
    if align is None:
        raise UserError(f"section at {addr:#x} does not follow the one ending at {prev_end:#x} "
                        "by alignment alone; --asm cannot reproduce that layout")
    return [f"    .balign {align}"]


def source_text(path, aliases: bool = True) -> str:
    """Re-assemblable source for an ELF: every section, symbol and instruction, branch
    targets as labels (synthetic ``L_<addr>`` where no symbol names them)."""
    image = read_elf(path)
    inside = [(s.addr, s.addr + s.size) for s in image.sections]
    names: dict[int, list[str]] = {}
    for sym in image.symbols:
        if sym.section_name is not None and not sym.name.startswith("$"):
            names.setdefault(sym.value, []).append(sym.name)
    targets = {t for s in image.sections if s.kind == "text" for pc, w in _words(s)
               if (t := _target_of(w, pc)) is not None and any(a <= t < b for a, b in inside)}
    for t in targets:
        names.setdefault(t, [f"L_{t:08x}"])
    dis = Disassembler(image.symbols, aliases)
    dis.labels = {addr: labels[0] for addr, labels in names.items()}
    out = [f"# re-assemblable source of {path}, by spikekal disasm --asm"]
    out += [f"    .globl {s.name}" for s in image.symbols
            if s.binding != "local" and s.name in names.get(s.value, ())
            and any(a <= s.value < b for a, b in inside)]
    out += [f"    .equ {s.name}, {s.value:#x}" for s in image.symbols if s.section_name is None]
    named = sorted(names)                 # bisected: linear time in the number of labels
    prev_end = None
    for section in sorted(image.sections, key=lambda s: s.addr):
        directive = {".text": ".text", ".data": ".data", ".bss": ".bss"}.get(section.name)
        out += [f"    {directive or '.section ' + section.name}"]
        out += _alignment_directive(prev_end, section.addr)
        prev_end = section.addr + section.size
        pos = 0
        while pos < section.size:
            addr = section.addr + pos
            out += [f"{label}:" for label in names.get(addr, [])]
            end = _next_after(named, addr, section.addr + section.size)
            if section.kind == "bss":
                out.append(f"    .zero {end - addr}")
                pos = end - section.addr
            elif section.kind == "text" and addr % 4 == 0 and end - addr >= 4:
                word = int.from_bytes(section.data[pos:pos + 4], "little")
                target = _target_of(word, addr)
                known = decode(word) is not None and (target is None or target in dis.labels)
                text = dis.text(word, addr) if known else f".word {word:#010x}"
                out.append("    " + text.replace("\t", " "))
                pos += 4
            else:
                chunk = section.data[pos:min(end - section.addr, pos + 16)]
                out.append("    .byte " + ", ".join(f"{b:#04x}" for b in chunk))
                pos += len(chunk)
    return "\n".join(out) + "\n"


def disassemble(path, *, aliases: bool = True, raw: bool = False, base: int = 0x8000_0000,
                source: bool = False) -> str:
    """The disassembly of the ELF (or, ``raw``, the binary image at ``base``) at ``path``:
    objdump's listing, or with ``source`` re-assemblable assembly (an ELF only: it needs
    the sections and symbols)."""
    if source:
        if raw or read_bytes(path)[:4] != ELF_MAGIC:
            raise UserError(f"{path}: not an ELF file; re-assemblable source needs an ELF")
        return source_text(path, aliases)
    return disassemble_file(path, aliases, raw, base)
