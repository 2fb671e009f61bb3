"""The instruction decoder, generated from the single-source table ``spikekal.isa.table``.

Each table row becomes one ``Case`` of a switch on the instruction word (its fixed
bits from ``match``/``mask``, the rest don't-care) that drives a constant ``Decoded``
payload derived from the row's ``unit``, ``fmt`` and ``operands``, and the row's
immediate (in a core without an NFU the NFU rows decode as ILLEGAL with ``nfu`` set). Only the ALU's
operation is looked up by mnemonic (``ALU_OPS``): it is semantics, not encoding.
A second switch on bits 31:20 recognises the table's counter CSRs (``CSRS``), so
execute only selects the counter.
"""
from amaranth import C, Cat, Module
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from spikekal.isa.table import CSRS, INSTRUCTIONS, Instr
from spikekal.hw.core.layouts import ASel, AluOp, Decoded, ImmFormat, Unit

UNITS = {"alu": Unit.ALU, "branch": Unit.BRANCH, "jump": Unit.JUMP, "load": Unit.LOAD,
         "store": Unit.STORE, "csr": Unit.CSR, "system": Unit.SYSTEM, "fence": Unit.FENCE,
         "mul": Unit.MUL, "div": Unit.DIV, "nfu": Unit.NFU}

# ALU operation of every ``alu`` row (lui/auipc add their immediate to zero/pc).
ALU_OPS = {"add": AluOp.ADD, "addi": AluOp.ADD, "lui": AluOp.ADD, "auipc": AluOp.ADD,
           "sub": AluOp.SUB, "sll": AluOp.SLL, "slli": AluOp.SLL, "slt": AluOp.SLT,
           "slti": AluOp.SLT, "sltu": AluOp.SLTU, "sltiu": AluOp.SLTU, "xor": AluOp.XOR,
           "xori": AluOp.XOR, "srl": AluOp.SRL, "srli": AluOp.SRL, "sra": AluOp.SRA,
           "srai": AluOp.SRA, "or": AluOp.OR, "ori": AluOp.OR, "and": AluOp.AND,
           "andi": AluOp.AND}


def pattern(instr: Instr) -> str:
    """The row's fixed bits as an Amaranth case pattern (bit 31 first, '-' = don't care)."""
    return "".join(("1" if instr.match >> bit & 1 else "0") if instr.mask >> bit & 1 else "-"
                   for bit in range(31, -1, -1))


def decoded_fields(instr: Instr, nfu: bool = True) -> dict:
    """The ``Decoded`` payload of one row, from its unit, format and operand list
    (an NFU row is ILLEGAL unless the core has an NFU)."""
    ops = instr.operands
    if instr.unit == "nfu" and not nfu:
        return {"unit": Unit.ILLEGAL, "imm": ImmFormat.NONE, "nfu": 1}
    unit = UNITS[instr.unit]
    fmt = instr.fmt
    imm = {"I": ImmFormat.I, "S": ImmFormat.S, "B": ImmFormat.B, "U": ImmFormat.U,
           "J": ImmFormat.J}.get(fmt, ImmFormat.NONE)
    if unit in (Unit.CSR, Unit.SYSTEM, Unit.FENCE):
        imm = ImmFormat.NONE  # their I field is a CSR number, funct12 or fence sets
    alu_op = ALU_OPS[instr.name] if unit == Unit.ALU else AluOp.ADD
    a_sel = ASel.RS1
    if instr.name == "lui":
        a_sel = ASel.ZERO
    elif instr.name == "auipc":
        a_sel = ASel.PC
    return {
        "unit": unit,
        "alu_op": alu_op,
        "imm": imm,
        "a_sel": a_sel,
        "b_imm": int(fmt in ("I", "S", "U")),
        "rs1_used": int("rs1" in ops or "mem" in ops),
        "rs2_used": int("rs2" in ops),
        "rd_write": int("rd" in ops),
        "is_jalr": int(instr.name == "jalr"),
        "is_ecall": int(instr.name == "ecall"),
        "nfu": int(unit == Unit.NFU),
    }


def counter_csrs():
    """(number, counter name, high half) for each counter CSR of the table."""
    rows = []
    for name, number in CSRS.items():
        base = name.removeprefix("m").removesuffix("h")
        if base not in ("cycle", "instret"):
            raise ValueError(f"CSR {name}: the core implements only the cycle/instret counters")
        rows.append((number, base, name.endswith("h")))
    return rows


def immediate(insn, fmt: ImmFormat):
    """The sign-extended immediate of format ``fmt`` in ``insn`` (RISC-V spec, 2.3)."""
    if fmt == ImmFormat.I:
        return insn[20:32].as_signed()
    if fmt == ImmFormat.S:
        return Cat(insn[7:12], insn[25:32]).as_signed()
    if fmt == ImmFormat.B:
        return Cat(C(0, 1), insn[8:12], insn[25:31], insn[7], insn[31]).as_signed()
    if fmt == ImmFormat.U:
        return Cat(C(0, 12), insn[12:32])
    if fmt == ImmFormat.J:
        return Cat(C(0, 1), insn[21:31], insn[20], insn[12:20], insn[31]).as_signed()
    return C(0, 32)


class Decoder(wiring.Component):
    """Combinational: instruction word in, ``Decoded`` and immediate out (ILLEGAL: no match)."""

    insn: In(32)
    dec: Out(Decoded)
    imm: Out(32)

    def __init__(self, *, nfu: bool = False):
        self._nfu = nfu
        super().__init__()

    def elaborate(self, platform):
        m = Module()
        with m.Switch(self.insn):
            for row in INSTRUCTIONS:
                fields = decoded_fields(row, self._nfu)
                with m.Case(pattern(row)):
                    m.d.comb += [self.dec.eq(Decoded.const(fields)),
                                 self.imm.eq(immediate(self.insn, fields["imm"]))]
            with m.Default():
                m.d.comb += self.dec.eq(Decoded.const({"unit": Unit.ILLEGAL}))
        dec = self.dec
        with m.Switch(self.insn[20:32]):
            for number, base, high in counter_csrs():
                with m.Case(number):
                    m.d.comb += [dec.csr_known.eq(1), dec.csr_cycle.eq(base == "cycle"),
                                 dec.csr_high.eq(high)]
        return m
