"""The ISS timing model: the one place that says how many cycles an instruction costs.

Every retired instruction costs one cycle; the penalties below are added on top. The
translated closures add what these methods say to the machine's stall counter (taken
branches add ``branch_taken`` directly).
The defaults are the cycle model of the RTL core (docs/core.md, "Cycle model"), so
the ISS predicts the core's ``cycle`` CSR reads and cycle count exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.isa.table import Instr, decode


@dataclass(frozen=True)
class TimingModel:
    """Extra cycles per event, on top of a base CPI of 1.

    branch_taken: a taken conditional branch (pipeline refill).
    jal / jalr: each jal / jalr (always redirect the fetch; separate because a core may
        resolve jal in decode and jalr only in execute).
    load_use: a load whose destination the next instruction reads.
    mul / div: each M-extension multiply / divide or remainder.
    nfu_issue: each NFU instruction, in addition to the NFU's own latency; an NFU
        instruction costs ``latency + nfu_issue`` cycles, ``latency`` being the golden
        model's result of the row's latency formula (1 = no stall).
    """

    branch_taken: int = 1
    jal: int = 1
    jalr: int = 1
    load_use: int = 1
    mul: int = 1
    div: int = 33
    nfu_issue: int = 1

    def static_extra(self, instr: Instr) -> int:
        """Extra cycles an instruction always costs (those not depending on data)."""
        if instr.unit == "mul":
            return self.mul
        if instr.unit == "div":
            return self.div
        if instr.name == "jal":
            return self.jal
        if instr.name == "jalr":
            return self.jalr
        return 0

    def load_extra(self, load_word: int, next_word: int | None) -> int:
        """Extra cycles of a load: ``load_use`` when the next instruction reads its rd."""
        rd = load_word >> 7 & 0x1F
        if not rd or next_word is None:
            return 0
        return self.load_use if rd in registers_read(decode(next_word), next_word) else 0

    def nfu_extra(self, latency: int) -> int:
        """Extra cycles of an NFU instruction whose golden latency is ``latency``."""
        return latency - 1 + self.nfu_issue


ECALL_READS = (17, 10)
"""a7 (the service number) and a0 (the exit code): ``ecall`` reads them, as the core does."""


def registers_read(instr: Instr | None, word: int) -> tuple[int, ...]:
    """The integer registers an instruction reads (x0 excluded): from its operand list,
    a7 and a0 for ``ecall``."""
    if instr is None:
        return ()
    if instr.name == "ecall":
        return ECALL_READS
    ops = instr.operands
    regs = []
    if "rs1" in ops or "mem" in ops:
        regs.append(word >> 15 & 0x1F)
    if "rs2" in ops:
        regs.append(word >> 20 & 0x1F)
    return tuple(r for r in regs if r)


DEFAULT_TIMING = TimingModel()
