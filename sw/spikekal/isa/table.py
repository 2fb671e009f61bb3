"""The single source of truth for every instruction the machine executes.

Each row gives a mnemonic, its encoding format, the fixed encoding fields,
the assembly operand syntax and the semantic class that executes it. The
assembler, disassembler, ISS decoder, Amaranth decoder and ``docs/isa.md``
are all derived from ``INSTRUCTIONS``; nothing else lists encodings.
(In the spirit of riscv/riscv-opcodes.)

Operand names used in ``operands``:
  rd, rs1, rs2   integer registers
  imm            12-bit signed immediate (I-type)
  shamt          5-bit shift amount (I-type shifts)
  mem            ``imm(rs1)`` address operand (loads: I-type; stores: S-type)
  btarget        B-type pc-relative target (13-bit signed, even)
  jtarget        J-type pc-relative target (21-bit signed, even)
  uimm           20-bit upper immediate (U-type)
  csr            12-bit CSR number or name
  zimm           5-bit unsigned immediate (CSR immediate forms)
  pred, succ     fence sets (``iorw`` letters)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

# Major opcodes (inst[6:0]).
OP_LUI = 0b0110111
OP_AUIPC = 0b0010111
OP_JAL = 0b1101111
OP_JALR = 0b1100111
OP_BRANCH = 0b1100011
OP_LOAD = 0b0000011
OP_STORE = 0b0100011
OP_IMM = 0b0010011
OP_OP = 0b0110011
OP_MISC_MEM = 0b0001111
OP_SYSTEM = 0b1110011
OP_CUSTOM0 = 0b0001011
OP_CUSTOM1 = 0b0101011


# The exit convention of ``ecall`` (Linux's exit system call number): a7 = ECALL_EXIT
# ends the run with exit code a0; any other a7 halts with the ``ecall`` reason.
ECALL_EXIT = 93


@dataclass(frozen=True)
class Instr:
    """One instruction: its fixed encoding fields and how it is written and executed.

    ``funct7`` for I-type shifts is imm[11:5]; ``funct12`` is the whole imm field
    of the SYSTEM instructions that fix it (ecall, ebreak). ``unit`` names the
    semantic class an executor dispatches on; ``extension`` groups rows for docs.
    """

    name: str
    fmt: str
    opcode: int
    funct3: int | None = None
    funct7: int | None = None
    funct12: int | None = None
    operands: tuple[str, ...] = ()
    unit: str = "alu"
    extension: str = "I"
    summary: str = ""
    # Extra attributes for the neuromorphic rows (latency formula etc.).
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def mask(self) -> int:
        """Bits of the instruction word fixed by this row."""
        m = 0x7F
        if self.funct3 is not None:
            m |= 0x7 << 12
        if self.funct7 is not None:
            m |= 0x7F << 25
        if self.funct12 is not None:
            m |= 0xFFF << 20 | 0x1F << 15 | 0x1F << 7
        return m

    @property
    def match(self) -> int:
        """Value of the fixed bits (``word & mask == match`` identifies the row)."""
        v = self.opcode
        if self.funct3 is not None:
            v |= self.funct3 << 12
        if self.funct7 is not None:
            v |= self.funct7 << 25
        if self.funct12 is not None:
            v |= self.funct12 << 20
        return v


def _r(name, f3, f7, unit, summary, ext="I", opcode=OP_OP):
    return Instr(name, "R", opcode, f3, f7, operands=("rd", "rs1", "rs2"), unit=unit,
                 extension=ext, summary=summary)


def _i(name, f3, unit, summary, operands=("rd", "rs1", "imm"), opcode=OP_IMM):
    return Instr(name, "I", opcode, f3, operands=operands, unit=unit, summary=summary)


def _shift(name, f3, f7, summary):
    return Instr(name, "I", OP_IMM, f3, f7, operands=("rd", "rs1", "shamt"), unit="alu",
                 summary=summary)


def _branch(name, f3, summary):
    return Instr(name, "B", OP_BRANCH, f3, operands=("rs1", "rs2", "btarget"), unit="branch",
                 summary=summary)


def _load(name, f3, summary):
    return Instr(name, "I", OP_LOAD, f3, operands=("rd", "mem"), unit="load", summary=summary)


def _store(name, f3, summary):
    return Instr(name, "S", OP_STORE, f3, operands=("rs2", "mem"), unit="store", summary=summary)


def _csr(name, f3, operands, summary):
    return Instr(name, "I", OP_SYSTEM, f3, operands=operands, unit="csr", extension="Zicsr",
                 summary=summary)


RV32I = [
    Instr("lui", "U", OP_LUI, operands=("rd", "uimm"), unit="alu", summary="rd = uimm << 12"),
    Instr("auipc", "U", OP_AUIPC, operands=("rd", "uimm"), unit="alu",
          summary="rd = pc + (uimm << 12)"),
    Instr("jal", "J", OP_JAL, operands=("rd", "jtarget"), unit="jump",
          summary="rd = pc + 4; pc = target"),
    Instr("jalr", "I", OP_JALR, 0b000, operands=("rd", "rs1", "imm"), unit="jump",
          summary="rd = pc + 4; pc = (rs1 + imm) & ~1"),
    _branch("beq", 0b000, "branch if rs1 == rs2"),
    _branch("bne", 0b001, "branch if rs1 != rs2"),
    _branch("blt", 0b100, "branch if rs1 < rs2 (signed)"),
    _branch("bge", 0b101, "branch if rs1 >= rs2 (signed)"),
    _branch("bltu", 0b110, "branch if rs1 < rs2 (unsigned)"),
    _branch("bgeu", 0b111, "branch if rs1 >= rs2 (unsigned)"),
    _load("lb", 0b000, "rd = sext(mem8[rs1 + imm])"),
    _load("lh", 0b001, "rd = sext(mem16[rs1 + imm])"),
    _load("lw", 0b010, "rd = mem32[rs1 + imm]"),
    _load("lbu", 0b100, "rd = zext(mem8[rs1 + imm])"),
    _load("lhu", 0b101, "rd = zext(mem16[rs1 + imm])"),
    _store("sb", 0b000, "mem8[rs1 + imm] = rs2"),
    _store("sh", 0b001, "mem16[rs1 + imm] = rs2"),
    _store("sw", 0b010, "mem32[rs1 + imm] = rs2"),
    _i("addi", 0b000, "alu", "rd = rs1 + imm"),
    _i("slti", 0b010, "alu", "rd = rs1 < imm (signed)"),
    _i("sltiu", 0b011, "alu", "rd = rs1 < imm (unsigned)"),
    _i("xori", 0b100, "alu", "rd = rs1 ^ imm"),
    _i("ori", 0b110, "alu", "rd = rs1 | imm"),
    _i("andi", 0b111, "alu", "rd = rs1 & imm"),
    _shift("slli", 0b001, 0b0000000, "rd = rs1 << shamt"),
    _shift("srli", 0b101, 0b0000000, "rd = rs1 >> shamt (logical)"),
    _shift("srai", 0b101, 0b0100000, "rd = rs1 >> shamt (arithmetic)"),
    _r("add", 0b000, 0b0000000, "alu", "rd = rs1 + rs2"),
    _r("sub", 0b000, 0b0100000, "alu", "rd = rs1 - rs2"),
    _r("sll", 0b001, 0b0000000, "alu", "rd = rs1 << rs2[4:0]"),
    _r("slt", 0b010, 0b0000000, "alu", "rd = rs1 < rs2 (signed)"),
    _r("sltu", 0b011, 0b0000000, "alu", "rd = rs1 < rs2 (unsigned)"),
    _r("xor", 0b100, 0b0000000, "alu", "rd = rs1 ^ rs2"),
    _r("srl", 0b101, 0b0000000, "alu", "rd = rs1 >> rs2[4:0] (logical)"),
    _r("sra", 0b101, 0b0100000, "alu", "rd = rs1 >> rs2[4:0] (arithmetic)"),
    _r("or", 0b110, 0b0000000, "alu", "rd = rs1 | rs2"),
    _r("and", 0b111, 0b0000000, "alu", "rd = rs1 & rs2"),
    Instr("fence", "I", OP_MISC_MEM, 0b000, operands=("pred", "succ"), unit="fence",
          summary="order memory accesses (a no-op on this in-order machine)"),
    Instr("ecall", "I", OP_SYSTEM, 0b000, funct12=0x000, unit="system",
          summary=f"environment call: a7 = {ECALL_EXIT} exits with code a0, anything else halts"),
    Instr("ebreak", "I", OP_SYSTEM, 0b000, funct12=0x001, unit="system",
          summary="breakpoint: halts the run"),
]

ZICSR = [
    _csr("csrrw", 0b001, ("rd", "csr", "rs1"), "rd = csr; csr = rs1"),
    _csr("csrrs", 0b010, ("rd", "csr", "rs1"), "rd = csr; csr |= rs1"),
    _csr("csrrc", 0b011, ("rd", "csr", "rs1"), "rd = csr; csr &= ~rs1"),
    _csr("csrrwi", 0b101, ("rd", "csr", "zimm"), "rd = csr; csr = zimm"),
    _csr("csrrsi", 0b110, ("rd", "csr", "zimm"), "rd = csr; csr |= zimm"),
    _csr("csrrci", 0b111, ("rd", "csr", "zimm"), "rd = csr; csr &= ~zimm"),
]

RV32M = [
    _r("mul", 0b000, 0b0000001, "mul", "rd = (rs1 * rs2)[31:0]", ext="M"),
    _r("mulh", 0b001, 0b0000001, "mul", "rd = (signed rs1 * signed rs2)[63:32]", ext="M"),
    _r("mulhsu", 0b010, 0b0000001, "mul", "rd = (signed rs1 * unsigned rs2)[63:32]", ext="M"),
    _r("mulhu", 0b011, 0b0000001, "mul", "rd = (unsigned rs1 * unsigned rs2)[63:32]", ext="M"),
    _r("div", 0b100, 0b0000001, "div", "rd = rs1 / rs2 (signed, towards zero)", ext="M"),
    _r("divu", 0b101, 0b0000001, "div", "rd = rs1 / rs2 (unsigned)", ext="M"),
    _r("rem", 0b110, 0b0000001, "div", "rd = rs1 % rs2 (signed)", ext="M"),
    _r("remu", 0b111, 0b0000001, "div", "rd = rs1 % rs2 (unsigned)", ext="M"),
]

# Counter CSRs (read-only user views and machine counters), Zicsr/Zicntr numbering.
CSRS = {
    "mcycle": 0xB00,
    "minstret": 0xB02,
    "mcycleh": 0xB80,
    "minstreth": 0xB82,
    "cycle": 0xC00,
    "instret": 0xC02,
    "cycleh": 0xC80,
    "instreth": 0xC82,
}

# ---------------------------------------------------------------------------
# The neuromorphic extension "Xnfu" (custom-0 / custom-1); semantics in
# spikekal.nfu.semantics, reference in docs/isa.md.
#
# custom-0 (0x0B), R-type, funct3 = 0, funct7 = operation: whole-range/layer ops.
# custom-1 (0x2B): R-type field access (funct3 0/1 neuron get/set, 2/3 synapse
# get/set, funct7 = field id) and I-type configuration (funct3 4 read, 5 write,
# imm = configuration register index).
#
# ``extra["latency"]`` is the cycle formula in LANES and the operation's effective
# counts: n (neurons in range), pre / post (layer counts after clipping), spikes
# (set bits of the mask inside the layer). ``spikekal.nfu.latency`` computes it.
# ``extra["op"]`` is the operation the row performs (``NFU_OPS``): the gateware's
# decoder, the golden model and the latency model dispatch on it, not on the name.


@dataclass(frozen=True)
class Field:
    """One field of a neuron or synapse: its name (the mnemonic's suffix), width (the
    ``NFUConfig`` attribute holding it, or a fixed number of bits), signedness, meaning."""

    name: str
    bits: str | int
    signed: bool
    text: str


# The neuron and synapse fields, in their field-id order (funct7 of the access rows):
# the golden model's ranges, the gateware's shapes and the index constants derive
# from these (``NFUConfig.field_range``, ``NeuronField``, ``SynapseField``).
NEURON_SCHEMA = (
    Field("v", "v_bits", True, "membrane potential V"),
    Field("i", "i_bits", True, "synaptic current I"),
    Field("tr", "trace_bits", False, "STDP trace"),
    Field("dec", "dec_bits", False, "decoder trace"),
    Field("bias", "bias_bits", True, "injected (direct) current"),
    Field("spk", 1, False, "spike flag"),
    Field("cnt", "cnt_bits", False, "spike count"),
)
SYNAPSE_SCHEMA = (
    Field("w", "w_bits", True, "weight"),
    Field("e", "e_bits", True, "eligibility"),
)
NEURON_FIELDS = tuple(f.name for f in NEURON_SCHEMA)
SYNAPSE_FIELDS = tuple(f.name for f in SYNAPSE_SCHEMA)
# Members made from the schemas, which a type checker cannot list (lookups are by name).
NeuronField = IntEnum(  # type: ignore[misc]
    "NeuronField", [(f.name.upper(), k) for k, f in enumerate(NEURON_SCHEMA)])
SynapseField = IntEnum(  # type: ignore[misc]
    "SynapseField", [(f.name.upper(), k) for k, f in enumerate(SYNAPSE_SCHEMA)])


def _nfu(name, fmt, opcode, f3, f7, operands, summary, latency, op, **extra):
    return Instr(name, fmt, opcode, f3, f7, operands=operands, unit="nfu", extension="Xnfu",
                 summary=summary, extra={"latency": latency, "op": op, **extra})


def _nfu_op(name, f7, operands, summary, latency):
    return _nfu(name, "R", OP_CUSTOM0, 0b000, f7, operands, summary, latency,
                op=name.removeprefix("nfu."), group="compute")


def _nfu_fields():
    rows = []
    for f3, kind, schema, index in ((0, "neuron", NEURON_SCHEMA, "neuron rs1"),
                                    (2, "synapse", SYNAPSE_SCHEMA, "synapse rs1")):
        suffix = kind[0]
        for fid, f in enumerate(schema):
            rows.append(_nfu(f"nfu.get.{f.name}", "R", OP_CUSTOM1, f3, fid, ("rd", "rs1"),
                             f"rd = {f.text} of {index}", "3", op=f"get_{suffix}",
                             group=kind, field=f.name))
            rows.append(_nfu(f"nfu.set.{f.name}", "R", OP_CUSTOM1, f3 + 1, fid, ("rs1", "rs2"),
                             f"{f.text} of {index} = saturate(rs2)", "1", op=f"set_{suffix}",
                             group=kind, field=f.name))
    return rows


NFU: list[Instr] = [
    _nfu_op("nfu.tick", 0, ("rd", "rs1", "rs2"),
            "advance neurons rs1 .. rs1+rs2-1 one tick; rd = their spike mask",
            "6 + ceil(n/LANES)"),
    _nfu_op("nfu.prop", 1, ("rs1", "rs2"),
            "add the weights of layer rs1's pre neurons set in mask rs2 to its post currents",
            "3 + spikes*ceil(post/LANES)"),
    _nfu_op("nfu.elig", 2, ("rs1",),
            "decay layer rs1's eligibilities and add the STDP terms of the last tick",
            "5 + pre*ceil(post/LANES)"),
    _nfu_op("nfu.reward", 3, ("rs1", "rs2"),
            "w += (R * e) >> lr on post neuron rs1[31:8] of layer rs1[7:0], R = rs2",
            "5 + ceil(pre/LANES)"),
    _nfu_op("nfu.inject", 4, ("rs1", "rs2"),
            "injected current of neuron rs1 = saturate(rs2 >> IN_SHIFT, rounded)", "1"),
    _nfu_op("nfu.clear", 5, ("rs1", "rs2"),
            "neurons rs1 .. rs1+rs2-1: V = V_REST, I, traces, spike flag and count = 0",
            "2 + ceil(n/LANES)"),
    *_nfu_fields(),
    _nfu("nfu.cfgr", "I", OP_CUSTOM1, 0b100, None, ("rd", "imm"),
         "rd = configuration register imm", "2", op="cfgr", group="config"),
    _nfu("nfu.cfgw", "I", OP_CUSTOM1, 0b101, None, ("rs1", "imm"),
         "configuration register imm = saturate(rs1)", "1", op="cfgw", group="config"),
]

# The NFU operations, in the order of their first row: tick .. clear, get_n / set_n
# (neuron field access), get_s / set_s (synapse field access), cfgr, cfgw.
NFU_OPS = tuple(dict.fromkeys(row.extra["op"] for row in NFU))



def insn_form(instr: Instr) -> str:
    """The GNU ``.insn`` spelling of an NFU row (operands not in the row are x0)."""
    regs = ["rd" if "rd" in instr.operands else "x0", "rs1" if "rs1" in instr.operands else "x0"]
    if instr.fmt == "R":
        rs2 = "rs2" if "rs2" in instr.operands else "x0"
        return (f".insn r {instr.opcode:#04x}, {instr.funct3}, {instr.funct7}, "
                f"{regs[0]}, {regs[1]}, {rs2}")
    return f".insn i {instr.opcode:#04x}, {instr.funct3}, {regs[0]}, {regs[1]}, imm"


INSTRUCTIONS: list[Instr] = RV32I + ZICSR + RV32M + NFU
BY_NAME: dict[str, Instr] = {i.name: i for i in INSTRUCTIONS}

ABI_NAMES = ("zero", "ra", "sp", "gp", "tp", "t0", "t1", "t2", "s0", "s1",
             "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7",
             "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11",
             "t3", "t4", "t5", "t6")

REGISTERS: dict[str, int] = {f"x{i}": i for i in range(32)}
REGISTERS.update({name: i for i, name in enumerate(ABI_NAMES)})
REGISTERS["fp"] = 8


def decode(word: int) -> Instr | None:
    """The row whose fixed bits match ``word``, or None (an illegal instruction)."""
    for instr in INSTRUCTIONS:
        if word & instr.mask == instr.match:
            return instr
    return None
