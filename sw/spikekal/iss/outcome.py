"""How a run ends: the halt reasons, their exit statuses and the report line.

Shared by every engine (the ISS and the pysim RTL engine), so that the same
program gives the same outcome, status and message whichever engine ran it.
"""
from __future__ import annotations

from dataclasses import dataclass

# reason -> (process exit status, human description). ``exit`` uses the program's code.
REASONS = {
    "exit": (None, "program exit"),
    "ecall": (117, "environment call other than exit (a7 != 93)"),
    "ebreak": (118, "breakpoint (ebreak)"),
    "illegal": (119, "illegal instruction"),
    "misaligned-fetch": (120, "instruction address misaligned (jump or branch target)"),
    "misaligned-access": (121, "load/store address misaligned"),
    "bus-error": (122, "bus error (access outside RAM and host device)"),
    "limit": (124, "run limit reached"),
}

STATUS = {reason: status for reason, (status, _) in REASONS.items() if status is not None}


class Halt(Exception):
    """Raised by an executing instruction to end the run; carries reason and detail.

    ``addr`` is the faulting data or target address where there is one, ``code``
    the program's exit code for ``exit``; ``retired`` says the raising instruction
    completed (the exit store). The run loop turns it into an ``Outcome``.
    """

    def __init__(self, reason: str, code: int | None = None, addr: int | None = None,
                 detail: str = "", retired: bool = False):
        super().__init__(reason)
        self.reason = reason
        self.code = code
        self.addr = addr
        self.detail = detail
        self.retired = retired


@dataclass(frozen=True)
class Outcome:
    """The end of a run: why, where, and the counters at that point.

    ``pc`` is the instruction that halted (it did not retire; for ``exit`` through the
    host device it is the store, which did retire; for ``limit`` the next one to run);
    ``word`` its instruction word when it could be fetched; ``instret`` the number of
    retired instructions; ``cycles`` the timing model's (or the RTL's) cycle count.
    """

    reason: str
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
        if self.reason == "exit":
            return self.code & 0xFF
        return STATUS[self.reason]

    def message(self, disassemble=None) -> str:
        """One line for stderr: reason, pc, instruction count and the instruction.

        ``disassemble(word, pc) -> str`` renders the instruction when given.
        """
        if self.reason == "exit":
            return (f"exit code {self.code} ({self.code & 0xFFFFFFFF:#x}) after "
                    f"{self.instret} instructions, {self.cycles} cycles")
        text = f"{REASONS[self.reason][1]} at pc {self.pc:#010x}"
        if self.word is not None:
            shown = disassemble(self.word, self.pc) if disassemble else ""
            text += f": {self.word:#010x}" + (f" ({shown})" if shown else "")
        if self.addr is not None:
            text += f", address {self.addr:#010x}"
        if self.detail:
            text += f", {self.detail}"
        return text + f", after {self.instret} instructions, {self.cycles} cycles"
