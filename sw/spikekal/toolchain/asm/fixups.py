"""Pass 2: with every section placed, evaluate the deferred fields and encode.

Branch offsets, ``%pcrel_hi``/``%pcrel_lo`` pairs, data words and symbol sizes
are plain absolute values now; each is range-checked against ``IMM_RANGES`` and
any error is reported at the column of the expression that caused it.
"""
from __future__ import annotations

from spikekal.toolchain.asm import expr
from spikekal.toolchain.asm.diagnostics import Diagnostics, SourceError
from spikekal.toolchain.asm.forms import Field, MachineOp
from spikekal.toolchain.asm.sections import Chunk, SectionBuffer
from spikekal.toolchain.asm.symbols import FileScope, SymbolTable, display_name
from spikekal.isa.encoding import IMM_RANGES, encode, sext
from spikekal.isa.table import CSRS

FIELD_WORDS = {"imm": "immediate", "mem": "offset", "shamt": "shift amount",
               "btarget": "branch offset", "jtarget": "jump offset",
               "uimm": "upper immediate", "csr": "CSR number", "zimm": "immediate"}


class Fixups:
    """Final values for one placed program: symbol addresses, fields, section bytes."""

    def __init__(self, symtab: SymbolTable, bases: dict, diags: Diagnostics, deferred_env,
                 buffers: list[SectionBuffer]):
        self.symtab = symtab
        self.bases = bases
        self.diags = diags
        self.deferred_env = deferred_env
        self.pcrel_hi_sites: dict[int, tuple] = {}
        self.collect_pcrel_hi_sites(buffers)

    def absolute(self, value: tuple) -> tuple:
        """A ``(number, section)`` value as ``(address, None)``."""
        number, section = value
        return (number if section is None else self.bases[section] + number), None

    def env(self, scope: FileScope, pc: int | None, dot: tuple) -> expr.Env:
        """Pass-2 view: every label is an address."""
        def symbol(name, col):
            return self.absolute(self.symtab.value(scope, name, col, self.deferred_env))
        return expr.Env(symbol, lambda: dot, pc, self.pcrel_lo)

    def collect_pcrel_hi_sites(self, buffers: list[SectionBuffer]) -> None:
        """Where each ``%pcrel_hi`` auipc is, so ``%pcrel_lo(label)`` can find its target."""
        for buf in buffers:
            for chunk in buf.chunks:
                for i, op in enumerate(chunk.ops):
                    imm = op.imm
                    if not isinstance(imm, Field):
                        continue
                    if imm.mode == "pcrel_hi":
                        node = imm.node
                    elif isinstance(imm.node, expr.Reloc) and imm.node.func == "pcrel_hi":
                        node = imm.node.arg
                    else:
                        continue
                    pc = self.bases[buf.key] + chunk.offset + 4 * i
                    self.pcrel_hi_sites[pc] = (node, chunk.scope)

    def pcrel_lo(self, label_addr: int, col: int) -> int:
        """``%pcrel_lo(label)``: the low part of the target of the auipc at ``label``."""
        site = self.pcrel_hi_sites.get(label_addr & 0xFFFFFFFF)
        if site is None:
            raise SourceError(col, f"%pcrel_lo must name the label of an auipc with "
                                   f"%pcrel_hi; there is none at {label_addr:#x}")
        node, scope = site
        target = self.value(node, self.env(scope, label_addr, (label_addr, None)))
        return expr.lo12(target - label_addr)

    def value(self, node, env: expr.Env, kind: str = "") -> int:
        """An absolute value in pass 2, undefined symbols reported at their column."""
        try:
            number, _ = expr.evaluate(node, env)
        except expr.Unresolved as exc:
            if exc.name.startswith("%"):
                raise SourceError(exc.col, f"{exc.name} is allowed only in an instruction "
                                           "operand") from None
            if kind == "csr":
                raise SourceError(exc.col, f"unknown CSR '{exc.name}' (known names: "
                                           f"{', '.join(CSRS)}; or give a number)") from None
            shown = display_name(exc.name)
            if shown != exc.name:
                raise SourceError(exc.col, f"undefined local label '{shown}' (no "
                                           f"'{shown[:-1]}:' after this line)") from None
            raise SourceError(exc.col, f"undefined symbol '{shown}'") from None
        return number

    def section_bytes(self, buf: SectionBuffer) -> bytes:
        """The finished contents of one input section (empty for bss)."""
        if buf.kind == "bss":
            return b""
        out = bytearray()
        base = self.bases[buf.key]
        for chunk in buf.chunks:
            addr = base + chunk.offset
            try:
                if chunk.ops:
                    out += b"".join(self.encode(op, addr + 4 * i, addr, chunk).to_bytes(4, "little")
                                    for i, op in enumerate(chunk.ops))
                elif chunk.values:
                    out += self.data_bytes(chunk, addr)
                else:
                    out += chunk.data
            except SourceError as exc:
                self.diags.error_at(chunk.stmt, exc.col, exc.message)
                out += bytes(chunk.size - (len(out) - chunk.offset))
        return bytes(out)

    def encode(self, op: MachineOp, pc: int, first_pc: int, chunk: Chunk) -> int:
        """The word of ``op`` at ``pc``; ``first_pc`` is its expansion's first word."""
        env = self.env(chunk.scope, pc, (first_pc, None))
        rs1 = op.rs1
        if isinstance(rs1, Field):
            rs1 = self.field_value(rs1, pc, first_pc, env)
        imm = op.imm
        if isinstance(imm, Field):
            imm = self.field_value(imm, pc, first_pc, env)
        return encode(op.instr, op.rd, rs1, op.rs2, imm)

    def field_value(self, f: Field, pc: int, first_pc: int, env: expr.Env) -> int:
        """A Field's value, range- and alignment-checked for its kind."""
        value = self.value(f.node, env, f.kind)
        if f.mode == "pcrel":
            value = sext(value - pc, 32)
        elif f.mode in ("pcrel_hi", "pcrel_lo"):
            delta = value - (first_pc + 4 * f.anchor)
            return expr.hi20(delta) if f.mode == "pcrel_hi" else expr.lo12(delta)
        low, high, step = IMM_RANGES[f.kind]
        what = FIELD_WORDS.get(f.kind, f.kind)
        col = expr.start_col(f.node)
        if not low <= value <= high:
            raise SourceError(col, f"{what} {value} out of range {low}..{high}")
        if value % step:
            raise SourceError(col, f"{what} {value} is misaligned: target must be a "
                                   f"multiple of {step} bytes from the instruction")
        return value

    def data_bytes(self, chunk: Chunk, addr: int) -> bytes:
        """A data directive's values, each checked to fit its width."""
        out = bytearray()
        bits = 8 * chunk.width
        for i, node in enumerate(chunk.values):
            here = addr + i * chunk.width
            value = self.value(node, self.env(chunk.scope, None, (here, None)))
            if bits < 64 and not -(1 << (bits - 1)) <= value < (1 << bits):
                raise SourceError(expr.start_col(node), f"value {value} does not fit in "
                                  f"{chunk.width} byte(s): range {-(1 << (bits - 1))}.."
                                  f"{(1 << bits) - 1}")
            out += (value & ((1 << bits) - 1)).to_bytes(chunk.width, "little")
        return bytes(out)
