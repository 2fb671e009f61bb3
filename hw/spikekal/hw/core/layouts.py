"""Internal opcodes, pipeline payloads and port signatures of the RV32IM core.

Everything that crosses a stage boundary or the core's edge is declared here, so a
reader finds the pipeline's vocabulary in one place (docs/core.md explains it); the
NFU's port is the NFU's (``spikekal.hw.nfu.port``).
"""
import types
from typing import TYPE_CHECKING, Any, TypeAlias

from amaranth.lib import data, enum, wiring
from amaranth.lib.wiring import In, Out

from spikekal.machine.outcome import Cause


# Cycles from reset to the first instruction's execute cycle (fetch address, fetch).
# The cycle counter starts at minus this, so the first instruction reads cycle = 0
# and every read equals "cycles before this instruction" (the ISS's definition);
# the privileged spec leaves the counters' reset value unspecified.
PIPELINE_FILL = 2


class Unit(enum.Enum, shape=4):  # type: ignore[call-arg]  # an untyped base to mypy
    """Which execute-stage unit an instruction uses (the table row's ``unit``)."""

    ILLEGAL = 0
    ALU = 1
    BRANCH = 2
    JUMP = 3
    LOAD = 4
    STORE = 5
    CSR = 6
    SYSTEM = 7
    FENCE = 8
    MUL = 9
    DIV = 10
    NFU = 11


class AluOp(enum.Enum, shape=4):  # type: ignore[call-arg]  # an untyped base to mypy
    """The ALU operation; U-type rows use ADD with operand A chosen by ``ASel``."""

    ADD = 0
    SUB = 1
    SLL = 2
    SLT = 3
    SLTU = 4
    XOR = 5
    SRL = 6
    SRA = 7
    OR = 8
    AND = 9


class ImmFormat(enum.Enum, shape=3):  # type: ignore[call-arg]  # an untyped base to mypy
    """Which immediate the instruction carries (its table format)."""

    NONE = 0
    I = 1  # noqa: E741 - the RISC-V I-type
    S = 2
    B = 3
    U = 4
    J = 5


class ASel(enum.Enum, shape=2):  # type: ignore[call-arg]  # an untyped base to mypy
    """Operand A of the ALU: rs1, the pc (auipc) or zero (lui)."""

    RS1 = 0
    PC = 1
    ZERO = 2


def _halt_body(namespace):
    namespace["__module__"] = __name__
    namespace["__doc__"] = """Why the run ends at this instruction (NONE: it does not end the run).

    The members and numbers of ``spikekal.machine.outcome.Cause``, which names each one's
    reason and detail text. EXIT is the exit store to the host device (it retires);
    every other cause but NONE is a trap: the instruction has no architectural effect.
    """
    namespace.update({cause.name: cause.value for cause in Cause})


if TYPE_CHECKING:
    Halt: TypeAlias = Any  # members made from Cause at import, which a type checker cannot see
else:
    Halt = types.new_class("Halt", (enum.Enum,), {"shape": 4}, _halt_body)


# What the decoder derives from the table row matching an instruction word.
Decoded = data.StructLayout({
    "unit": Unit,
    "alu_op": AluOp,
    "imm": ImmFormat,
    "a_sel": ASel,
    "b_imm": 1,       # ALU operand B is the immediate (else rs2)
    "rs1_used": 1,
    "rs2_used": 1,
    "rd_write": 1,
    "is_jalr": 1,
    "is_ecall": 1,
    "nfu": 1,         # an NFU row of the table (decoded as ILLEGAL in a core without one)
    # the CSR number (bits 31:20, decoded for every word): a counter of the table,
    # which one (cycle, else instret) and which half (high: bits 63:32)
    "csr_known": 1,
    "csr_cycle": 1,
    "csr_high": 1,
})

# Fetch -> execute payload: the decoded instruction and its source register numbers.
FetchOut = data.StructLayout({
    "valid": 1,
    "pc": 32,
    "insn": 32,
    "dec": Decoded,
    "imm": 32,
    "ferr": 1,        # the fetch was a bus error (insn is then 0, an illegal word)
    "rs1": 5,         # register numbers read (a7/a0 for ecall)
    "rs2": 5,
    "fetch_pc": 32,   # pc of the word in fetch behind it
    # decided as the instruction ahead left execute (so execute compares no register
    # numbers): it writes rs1 / rs2 and is no load, so its result is forwarded; it is a
    # load writing a register this one reads, so this one waits a cycle. All three are
    # cleared while execute stalls (the instruction ahead has then left M/W).
    "fwd_rs1": 1,
    "fwd_rs2": 1,
    "load_use": 1,
})

# The last register write a stalled execute has missed (memory/writeback -> execute):
# whether it went to the stalled instruction's rs1, to its rs2 (decided when it was
# written, so the operand's choice is two register bits, not a compare), and its value.
Forward = data.StructLayout({
    "rs1": 1,
    "rs2": 1,
    "value": 32,
})

# Execute -> memory/writeback payload.
ExecuteOut = data.StructLayout({
    "valid": 1,
    "pc": 32,
    "insn": 32,
    "rd": 5,
    "rd_write": 1,    # writes rd (rd != 0 and no trap)
    "result": 32,     # rd value for every class but loads
    "is_load": 1,
    "funct3": 3,      # load width and signedness
    "mem_addr": 32,
    "mem_rmask": 4,
    "mem_wmask": 4,
    "mem_wdata": 32,
    "mem_size": 2,    # log2 of a load's or store's access bytes (also when it traps)
    "nfu": 1,         # an NFU row of the table
    "illegal": 2,     # why it is illegal (an ``Illegal``), when halt is ILLEGAL
    "halt": Halt,
    "halt_value": 32,
    "unit_wait": 16,  # cycles execute waited on its own unit (divider, NFU)
})

# One retired (or trapping) instruction, in the spirit of RVFI; everything an engine
# reports about it is here, so no engine decodes the word again
# (``spikekal.hw.core.retirement`` reads it). Memory data are aligned to ``mem_addr``
# (byte i of the data is at mem_addr + i); masks say which bytes are valid.
# ``halt`` is a ``Cause`` number; ``halt_value``: the exit code (EXIT, ECALL_EXIT), a7
# (ECALL), the faulting address (MISALIGNED_*, BUS_ERROR_*), the instruction word
# (ILLEGAL), else 0. ``mem_size``: log2 of the bytes of a load or store (also when it
# traps; 0 for other instructions). ``nfu``: an NFU instruction. ``illegal``: why an
# ILLEGAL instruction is illegal (an ``iss.outcome.Illegal``). ``unit_wait``: cycles the
# instruction waited in execute for its own
# unit (the divider's or NFU's latency; 0 for single-cycle instructions; load-use
# stalls are not counted), saturating.
Retirement = data.StructLayout({
    "valid": 1,
    "order": 64,
    "pc": 32,
    "insn": 32,
    "trap": 1,
    "halt": Halt,
    "halt_value": 32,
    "rd_addr": 5,
    "rd_wdata": 32,
    "mem_addr": 32,
    "mem_rmask": 4,
    "mem_wmask": 4,
    "mem_rdata": 32,
    "mem_wdata": 32,
    "mem_size": 2,
    "nfu": 1,
    "illegal": 2,
    "unit_wait": 16,
})


class FetchBus(wiring.Signature):
    """Instruction port: the word at ``addr`` is on ``data`` in the next cycle (when ``en``)."""

    def __init__(self):
        super().__init__({
            "addr": Out(32),
            "en": Out(1),
            "data": In(32),
        })


class DataBus(wiring.Signature):
    """Data port: one load or store per cycle, load data on ``rdata`` in the next cycle.

    ``en`` performs the access (only ever one the core's ``MemoryMap`` allows);
    ``wmask``/``wdata`` are byte lanes of the word at ``addr & ~3``.
    """

    def __init__(self):
        super().__init__({
            "addr": Out(32),
            "en": Out(1),
            "write": Out(1),
            "wmask": Out(4),
            "wdata": Out(32),
            "rdata": In(32),
        })
