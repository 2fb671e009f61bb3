"""GNU as pseudo-instructions and extra operand forms for RV32IM + Zicsr (as in riscv-opc.c).

Each expands to table rows only, with exactly the sequence GNU's ``-march=rv32im``
emits without relaxation (``li`` per GNU ``load_const``; ``call``/``tail``/``la``
as ``auipc`` pairs; ``tail`` and ``call rd, sym`` through ``t1``).
"""
from __future__ import annotations

from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.forms import Field, Form, MachineOp, row_op
from spikekal.isa.encoding import sext
from spikekal.isa.table import BY_NAME, CSRS, INSTRUCTIONS

ZERO, RA, T1 = 0, 1, 6


def _op(name: str, rd: int = 0, rs1=0, rs2: int = 0, imm=0) -> MachineOp:
    return MachineOp(BY_NAME[name], rd, rs1, rs2, imm)


def li_sequence(rd: int, value: int) -> list[MachineOp]:
    """GNU ``load_const`` for RV32: ``addi`` alone, ``lui`` alone, or ``lui`` + ``addi``."""
    if 0 <= value <= 0xFFFFFFFF:
        value = sext(value, 32)
    lower = sext(value, 12)
    upper = value - lower
    ops = []
    if upper:
        ops.append(_op("lui", rd, imm=(upper & 0xFFFFFFFF) >> 12))
    if lower or not ops:
        ops.append(_op("addi", rd, rd if ops else ZERO, imm=lower))
    return ops


def long_branch(op: MachineOp) -> list[MachineOp]:
    """GNU's long form of an out-of-range conditional branch: the inverse branch over a
    ``jal x0`` to the target (the inverse row differs in funct3 bit 0)."""
    funct3 = op.instr.funct3
    assert funct3 is not None and isinstance(op.imm, Field), "a branch to a symbol"
    inverse = next(i for i in INSTRUCTIONS if i.unit == "branch" and i.opcode == op.instr.opcode
                   and i.funct3 == funct3 ^ 1)
    return [MachineOp(inverse, 0, op.rs1, op.rs2, 8),
            _op("jal", ZERO, imm=Field(op.imm.node, "jtarget", "pcrel"))]


def _li(v, const):
    node = v["value"]
    value = const(node, "li needs a constant defined before this line (use la for addresses)")
    if not -(1 << 31) <= value <= 0xFFFFFFFF:
        raise SourceError(node.col, f"li value {value} out of range "
                                    f"-2147483648..4294967295 (32 bits)")
    return li_sequence(v["rd"], value)


def _pcrel_pair(v, auipc_rd: int, second: MachineOp, kind: str) -> list[MachineOp]:
    """``auipc`` with the high part of (symbol - pc), then ``second`` with the low part."""
    target = v["symbol"]
    second.imm = Field(target, kind, "pcrel_lo", 0)
    return [_op("auipc", auipc_rd, imm=Field(target, "uimm", "pcrel_hi", 0)), second]


def _alias(name, kinds, build):
    """A form whose expansion is one row built from the operand values."""
    return Form(name, kinds, lambda v, const: [build(v)])


def _branch_forms():
    forms = []
    for name, row, zero_first in (("beqz", "beq", False), ("bnez", "bne", False),
                                  ("blez", "bge", True), ("bgez", "bge", False),
                                  ("bltz", "blt", False), ("bgtz", "blt", True)):
        forms.append(_alias(name, ("rs", "btarget"), lambda v, row=row, zf=zero_first: _op(
            row, rs1=ZERO if zf else v["rs"], rs2=v["rs"] if zf else ZERO,
            imm=Field(v["btarget"], "btarget", "pcrel"))))
    for name, row in (("bgt", "blt"), ("ble", "bge"), ("bgtu", "bltu"), ("bleu", "bgeu")):
        forms.append(_alias(name, ("rs", "rt", "btarget"), lambda v, row=row: _op(
            row, rs1=v["rt"], rs2=v["rs"], imm=Field(v["btarget"], "btarget", "pcrel"))))
    return forms


def _jump_forms():
    def jalr(rd, base, offset=0):
        return _op("jalr", rd, base, imm=Field(offset, "imm") if offset != 0 else 0)

    forms = [
        _alias("j", ("jtarget",), lambda v: _op("jal", ZERO, imm=Field(v["jtarget"], "jtarget",
                                                                       "pcrel"))),
        _alias("jal", ("jtarget",), lambda v: _op("jal", RA, imm=Field(v["jtarget"], "jtarget",
                                                                       "pcrel"))),
        _alias("ret", (), lambda v: _op("jalr", ZERO, RA)),
        Form("call", ("symbol",), lambda v, c: _pcrel_pair(v, RA, _op("jalr", RA, RA), "imm")),
        Form("call", ("rd", "symbol"),
             lambda v, c: _pcrel_pair(v, T1, _op("jalr", v["rd"], T1), "imm")),
        Form("tail", ("symbol",), lambda v, c: _pcrel_pair(v, T1, _op("jalr", ZERO, T1), "imm")),
        Form("jump", ("symbol", "rt"),
             lambda v, c: _pcrel_pair(v, v["rt"], _op("jalr", ZERO, v["rt"]), "imm")),
    ]
    for name, rd in (("jr", ZERO), ("jalr", RA)):
        forms += [
            _alias(name, ("rs",), lambda v, rd=rd: jalr(rd, v["rs"])),
            _alias(name, ("mem",), lambda v, rd=rd: jalr(rd, v["mem"][1], v["mem"][0])),
            _alias(name, ("rs", "imm"), lambda v, rd=rd: jalr(rd, v["rs"], v["imm"])),
        ]
    forms += [
        _alias("jalr", ("rd", "rs"), lambda v: jalr(v["rd"], v["rs"])),
        _alias("jalr", ("rd", "mem"), lambda v: jalr(v["rd"], v["mem"][1], v["mem"][0])),
    ]
    return forms


def _csr_forms():
    forms = [_alias("csrr", ("rd", "csr"), lambda v: _op("csrrs", v["rd"], ZERO,
                                                          imm=Field(v["csr"], "csr")))]
    for name, row in (("csrw", "csrrw"), ("csrs", "csrrs"), ("csrc", "csrrc")):
        forms += [
            _alias(name, ("csr", "rs"), lambda v, row=row: _op(row, ZERO, v["rs"],
                                                               imm=Field(v["csr"], "csr"))),
            _alias(name, ("csr", "zimm"), lambda v, row=row: _op(
                row + "i", ZERO, Field(v["zimm"], "zimm"), imm=Field(v["csr"], "csr"))),
            _alias(name + "i", ("csr", "zimm"), lambda v, row=row: _op(
                row + "i", ZERO, Field(v["zimm"], "zimm"), imm=Field(v["csr"], "csr"))),
            _alias(row, ("rd", "csr", "zimm"), lambda v, row=row: _op(
                row + "i", v["rd"], Field(v["zimm"], "zimm"), imm=Field(v["csr"], "csr"))),
        ]
    for counter in ("cycle", "instret", "cycleh", "instreth"):
        forms.append(_alias("rd" + counter, ("rd",), lambda v, n=CSRS[counter]: _op(
            "csrrs", v["rd"], ZERO, imm=n)))
    forms.append(_alias("unimp", (), lambda v: _op("csrrw", ZERO, ZERO, imm=CSRS["cycle"])))
    return forms


def _memory_forms():
    """``lw rd, symbol`` and ``sw rs2, symbol, rt``: pc-relative global access."""
    forms = []
    for instr in INSTRUCTIONS:
        if instr.unit == "load":
            forms.append(Form(instr.name, ("rd", "symbol"), lambda v, c, i=instr: _pcrel_pair(
                v, v["rd"], MachineOp(i, v["rd"], v["rd"]), "mem")))
        elif instr.unit == "store":
            forms.append(Form(instr.name, ("rs2", "symbol", "rt"), lambda v, c, i=instr:
                              _pcrel_pair(v, v["rt"], MachineOp(i, 0, v["rt"], v["rs2"]), "mem")))
    return forms


def _immediate_alias_forms():
    """GNU accepts ``add rd, rs1, imm`` for ``addi`` (and so on for every register-register
    row whose immediate twin is in the table), as objdump's alias output writes it."""
    forms = []
    for instr in INSTRUCTIONS:
        if instr.fmt != "R" or instr.unit != "alu":
            continue
        twin = BY_NAME.get(instr.name + "i") or BY_NAME.get(instr.name[:-1] + "iu")
        if twin is not None and twin.operands[:2] == ("rd", "rs1"):
            forms.append(Form(instr.name, twin.operands,
                              lambda v, const, twin=twin: [row_op(twin, v)]))
    return forms


PSEUDO_FORMS: list[Form] = [
    _alias("nop", (), lambda v: _op("addi")),
    Form("li", ("rd", "value"), _li),
    Form("la", ("rd", "symbol"), lambda v, c: _pcrel_pair(v, v["rd"], _op("addi", v["rd"],
                                                                          v["rd"]), "imm")),
    Form("lla", ("rd", "symbol"), lambda v, c: _pcrel_pair(v, v["rd"], _op("addi", v["rd"],
                                                                           v["rd"]), "imm")),
    _alias("mv", ("rd", "rs"), lambda v: _op("addi", v["rd"], v["rs"])),
    _alias("not", ("rd", "rs"), lambda v: _op("xori", v["rd"], v["rs"], imm=-1)),
    _alias("neg", ("rd", "rs"), lambda v: _op("sub", v["rd"], ZERO, v["rs"])),
    _alias("seqz", ("rd", "rs"), lambda v: _op("sltiu", v["rd"], v["rs"], imm=1)),
    _alias("snez", ("rd", "rs"), lambda v: _op("sltu", v["rd"], ZERO, v["rs"])),
    _alias("sltz", ("rd", "rs"), lambda v: _op("slt", v["rd"], v["rs"], ZERO)),
    _alias("sgtz", ("rd", "rs"), lambda v: _op("slt", v["rd"], ZERO, v["rs"])),
    _alias("sgt", ("rd", "rs", "rt"), lambda v: _op("slt", v["rd"], v["rt"], v["rs"])),
    _alias("sgtu", ("rd", "rs", "rt"), lambda v: _op("sltu", v["rd"], v["rt"], v["rs"])),
    _alias("move", ("rd", "rs"), lambda v: _op("addi", v["rd"], v["rs"])),
    _alias("zext.b", ("rd", "rs"), lambda v: _op("andi", v["rd"], v["rs"], imm=255)),
    _alias("scall", (), lambda v: _op("ecall")),
    _alias("sbreak", (), lambda v: _op("ebreak")),
    _alias("fence", (), lambda v: _op("fence", imm=0xFF)),
    *_branch_forms(),
    *_jump_forms(),
    *_csr_forms(),
    *_memory_forms(),
    *_immediate_alias_forms(),
]
