"""How a run ends: the halt reasons and causes, their exit statuses and texts, the report line.

Shared by every engine (the ISS and the RTL engines), so that the same program gives
the same outcome, status and message whichever engine ran it. ``Reason`` is what a
report says (and the exit status); ``Cause`` is the finer code an instruction halts
with, naming its reason and the detail text: the ISS raises ``Halt(cause, ...)``,
the core's retirement record carries the cause's number (``hw.core.layouts.Halt`` is
built from ``Cause``), and both turn it into the same ``Outcome``.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

from spikekal.isa.table import ECALL_EXIT

# Every engine stops after this many instructions unless told otherwise: a run that does
# not halt is a reported outcome (``Reason.LIMIT``), not a hang.
DEFAULT_MAX_INSNS = 100_000_000


class Reason(StrEnum):
    """Why a run ended: the value is the name reports use; ``status`` the process exit
    status (None for ``exit``: the program's code), ``text`` the human description."""

    status: int | None
    text: str

    def __new__(cls, value: str, status: int | None = None, text: str = ""):
        member = str.__new__(cls, value)
        member._value_ = value
        member.status = status
        member.text = text
        return member

    EXIT = "exit", None, "program exit"
    ECALL = "ecall", 117, f"environment call other than exit (a7 != {ECALL_EXIT})"
    EBREAK = "ebreak", 118, "breakpoint (ebreak)"
    ILLEGAL = "illegal", 119, "illegal instruction"
    MISALIGNED_FETCH = ("misaligned-fetch", 120,
                        "instruction address misaligned (jump or branch target)")
    MISALIGNED_ACCESS = "misaligned-access", 121, "load/store address misaligned"
    BUS_ERROR = "bus-error", 122, "bus error (access outside RAM and host device)"
    LIMIT = "limit", 124, "run limit reached"


STATUS = {reason.value: reason.status for reason in Reason if reason.status is not None}


class Illegal(IntEnum):
    """Why an instruction is illegal (the retirement record's ``illegal``), with the
    detail text, a format string over ``csr`` (the CSR number)."""

    detail: str

    def __new__(cls, number: int, detail: str = ""):
        member = int.__new__(cls, number)
        member._value_ = number
        member.detail = detail
        return member

    NO_ROW = 0, ""                               # no table row matches the word
    NO_NFU = 1, "no NFU attached to this machine"
    CSR_MISSING = 2, "CSR {csr:#05x} not implemented"
    CSR_READ_ONLY = 3, "write to read-only CSR {csr:#05x}"


class Cause(IntEnum):
    """What an instruction halts with: its number (the retirement record's ``halt``), its
    ``reason`` and its ``detail`` text, a format string over ``value`` (a7) and ``size``
    (bytes of a load or store); ILLEGAL's text is its ``Illegal``'s. NONE: the
    instruction does not halt. EXIT and ECALL_EXIT end the run with the program's code;
    every other cause is a trap (the instruction has no effect). MISALIGNED_PC is an
    entry point no core can start at (the engines report it without running).
    """

    reason: Reason | None
    detail: str

    def __new__(cls, number: int, reason: Reason | None = None, detail: str = ""):
        member = int.__new__(cls, number)
        member._value_ = number
        member.reason = reason
        member.detail = detail
        return member

    NONE = 0, None
    EXIT = 1, Reason.EXIT                       # the word store to the host exit register
    ECALL_EXIT = 2, Reason.EXIT                 # ecall with a7 = ECALL_EXIT, code in a0
    ECALL = 3, Reason.ECALL, "a7 = {value}"
    EBREAK = 4, Reason.EBREAK
    ILLEGAL = 5, Reason.ILLEGAL
    MISALIGNED_FETCH = 6, Reason.MISALIGNED_FETCH, "target not 4-byte aligned"
    MISALIGNED_LOAD = 7, Reason.MISALIGNED_ACCESS, "{size}-byte load"
    MISALIGNED_STORE = 8, Reason.MISALIGNED_ACCESS, "{size}-byte store"
    BUS_ERROR_FETCH = 9, Reason.BUS_ERROR, "instruction fetch outside RAM"
    BUS_ERROR_LOAD = 10, Reason.BUS_ERROR, "{size}-byte load"
    BUS_ERROR_STORE = 11, Reason.BUS_ERROR, "{size}-byte store"
    MISALIGNED_PC = 12, Reason.MISALIGNED_FETCH, "pc not 4-byte aligned"

    def describe(self, value: int = 0, size: int = 0, illegal: Illegal = Illegal.NO_ROW,
                 csr: int = 0) -> str:
        """The detail text of this cause for these operands."""
        if self == Cause.ILLEGAL:
            return illegal.detail.format(csr=csr)
        return self.detail.format(value=value, size=size)


class Halt(Exception):
    """Raised by an executing instruction to end the run: its ``Cause`` and the values
    the outcome reports.

    ``addr`` is the faulting data or target address where there is one, ``code``
    the program's exit code for an exit; ``retired`` says the raising instruction
    completed (the exit store); ``value``, ``size``, ``illegal`` and ``csr`` fill the
    cause's detail text. The run loop turns it into an ``Outcome``.
    """

    def __init__(self, cause: Cause, code: int | None = None, addr: int | None = None,
                 retired: bool = False, value: int = 0, size: int = 0,
                 illegal: Illegal = Illegal.NO_ROW, csr: int = 0):
        super().__init__(cause.name)
        if cause.reason is None:
            raise ValueError("Cause.NONE does not end a run")
        self.cause = cause
        self.reason: Reason = cause.reason
        self.code = code
        self.addr = addr
        self.detail = cause.describe(value, size, illegal, csr)
        self.retired = retired


@dataclass(frozen=True)
class Outcome:
    """The end of a run: why, where, and the counters at that point.

    ``reason`` is a ``Reason`` (equal to its name as a string); ``pc`` is the
    instruction that halted (it did not retire; for ``exit`` through the host device
    it is the store, which did retire; for ``limit`` the next one to run); ``word``
    its instruction word when it could be fetched; ``instret`` the number of retired
    instructions; ``cycles`` the timing model's (or the RTL's) cycle count.
    """

    reason: Reason
    pc: int
    instret: int
    cycles: int
    code: int | None = None
    word: int | None = None
    addr: int | None = None
    detail: str = ""

    @property
    def status(self) -> int:
        """The process exit status: the program's code (low 8 bits) or the reason's."""
        if self.reason == Reason.EXIT:
            assert self.code is not None, "an exit carries the program's code"
            return self.code & 0xFF
        return STATUS[self.reason]

    def message(self, disassemble=None) -> str:
        """One line for stderr: reason, pc, instruction count and the instruction.

        ``disassemble(word, pc) -> str`` renders the instruction when given.
        """
        if self.reason == Reason.EXIT:
            assert self.code is not None, "an exit carries the program's code"
            return (f"exit code {self.code} ({self.code & 0xFFFFFFFF:#x}) after "
                    f"{self.instret} instructions, {self.cycles} cycles")
        text = f"{self.reason.text} at pc {self.pc:#010x}"
        if self.word is not None:
            shown = disassemble(self.word, self.pc) if disassemble else ""
            text += f": {self.word:#010x}" + (f" ({shown})" if shown else "")
        if self.addr is not None:
            text += f", address {self.addr:#010x}"
        if self.detail:
            text += f", {self.detail}"
        return text + f", after {self.instret} instructions, {self.cycles} cycles"


def misaligned_entry(entry: int) -> Outcome:
    """What every engine reports, without running, for an entry point that is not 4-byte
    aligned: no core can be reset there."""
    cause = Cause.MISALIGNED_PC
    return Outcome(Reason.MISALIGNED_FETCH, entry, 0, 0, addr=entry, detail=cause.describe())
