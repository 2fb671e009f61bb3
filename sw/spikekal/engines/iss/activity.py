"""Activity counters of an ISS run, the counts of the energy model (docs/energy.md).

``Machine(activity=Counters())`` makes ``translate`` wrap every closure in one that
counts its retirements (per translation, so that self-modifying code counts what
really ran), the taken branches, stores by target and the NFU's events
(``spikekal.nfu.activity``); a plain run pays nothing. ``Counters.events`` turns
the counters of a run, or of the stretch between two snapshots, into ``EVENTS``:
the same counts the RTL's observer (``spikekal.hw.activity``) takes from the
gateware, which a test holds equal. What the RTL does beyond the instructions comes
from its cycle model (docs/core.md), the ISS's timing model: the core fetches one
word and reads both register-file ports in every cycle execute does not stall (so a
redirect's squashed word is fetched too), and execute stalls ``mul`` cycles per
multiply, ``div`` per division, ``load_use`` per load-use pair and an NFU instruction's latency.
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.engines.iss.control import CONDITIONS
from spikekal.engines.iss.machine import MASK32, RAM_BASE
from spikekal.machine.outcome import Halt
from spikekal.engines.iss.system import NeedsInstret
from spikekal.machine.activity import EVENTS, NFU_EVENTS
from spikekal.nfu import activity as nfu_activity


# counters the closures add to as they run (the rest follow from what retired)
_DYNAMIC = ("branch_taken", "ram_store", "host_store", "nfu_stall", *NFU_EVENTS)
# each branch's condition on rs1 and rs2 (the ISS's own rows), to count it taken
_TEST = {name: eval(f"lambda R, a, b: {condition}", {"SIGN": 0x8000_0000})
         for name, condition in CONDITIONS.items()}


@dataclass(frozen=True)
class Snapshot:
    """The counters before one instruction: retirements per translation, the dynamic
    counters, the timing model's stall cycles."""

    hits: tuple[int, ...]
    dynamic: dict[str, int]
    stall: int


class Counters:
    """The counters of one ISS run; ``marks`` maps a pc to the visits of it (0 the first)
    before which to take a ``Snapshot`` (``snapshots[pc][visit]``)."""

    def __init__(self, marks: dict[int, set[int]] | None = None):
        self.marks = marks or {}
        self.snapshots: dict[int, dict[int, Snapshot]] = {pc: {} for pc in self.marks}
        self.static: list[dict[str, int]] = []   # per translation: what one retirement counts
        self.hits: list[int] = []
        self.dynamic = dict.fromkeys(_DYNAMIC, 0)
        self.machine = None

    def snapshot(self) -> Snapshot:
        """The counters now (between two instructions)."""
        assert self.machine is not None, "the counters of a machine that ran"
        return Snapshot(tuple(self.hits), dict(self.dynamic), self.machine.stall[0])

    def events(self, start: Snapshot | None = None, end: Snapshot | None = None
               ) -> dict[str, int]:
        """``EVENTS`` counted between ``start`` (default: the run's start) and ``end``
        (default: now)."""
        end = end or self.snapshot()
        before = start.hits if start else ()
        out = dict.fromkeys(EVENTS + ("execute_stall", "load_stall"), 0)
        stalls = end.stall - (start.stall if start else 0)
        instret = 0
        for k, static in enumerate(self.static[:len(end.hits)]):
            ran = end.hits[k] - (before[k] if k < len(before) else 0)
            if ran:
                instret += ran
                for event, per in static.items():
                    out[event] += per * ran
        for event, value in end.dynamic.items():
            out[event] = out.get(event, 0) + value - (start.dynamic[event] if start else 0)
        stalled = out.pop("execute_stall") + out.pop("load_stall") + out.pop("nfu_stall")
        out["cycles"] = instret + stalls
        out["fetch"] = out["cycles"] - stalled
        out["rf_read"] = 2 * out["fetch"]
        return out

    # -- the wrappers translate() installs ---------------------------------------------------
    def wrap(self, m, instr, word: int, pc: int, closure):
        """``closure`` (the translation of ``word`` at ``pc``) counting what it does."""
        self.machine = m
        k = len(self.hits)
        self.hits.append(0)
        self.static.append(_static(m, instr, word, pc))
        hits, dynamic = self.hits, self.dynamic
        if instr.unit == "branch":
            counted = _branch(m, instr, word, closure, hits, k, dynamic)
        elif instr.unit == "store":
            counted = _store(m, word, closure, hits, k, dynamic)
        elif instr.unit == "nfu":
            counted = _nfu(m, instr, word, closure, hits, k, dynamic)
        elif instr.unit == "csr":
            counted = _csr(closure, hits, k)
        else:
            counted = _plain(closure, hits, k)
        if pc in self.marks:
            return _marked(self, self.marks[pc], self.snapshots[pc], counted)
        return counted


def _static(m, instr, word: int, pc: int) -> dict[str, int]:
    """What one retirement of ``word`` counts whatever the data."""
    timing, rd = m.timing, word >> 7 & 0x1F
    static = {f"insn.{instr.unit}": 1, "execute_stall": 0, "load_stall": 0}
    if rd and "rd" in instr.operands:
        static["rf_write"] = 1
    if instr.unit == "load":
        static["ram_load"] = 1
        static["load_stall"] = timing.load_extra(word, m.fetch(pc + 4))
    if instr.unit in ("mul", "div"):        # the multiplier's second cycle, the divider's
        static["execute_stall"] = timing.static_extra(instr)
    if instr.unit == "nfu":
        static[f"nfu.{instr.extra['op']}"] = 1
    return static


def _plain(closure, hits, k):
    def counted():
        try:
            npc = closure()
        except Halt as halt:
            hits[k] += halt.retired
            raise
        hits[k] += 1
        return npc
    return counted


def _branch(m, instr, word, closure, hits, k, dynamic):
    R, a, b, taken = m.regs, word >> 15 & 0x1F, word >> 20 & 0x1F, _TEST[instr.name]

    def counted():
        jumps = taken(R, a, b)
        npc = closure()          # a taken branch to a misaligned target raises here
        hits[k] += 1
        if jumps:
            dynamic["branch_taken"] += 1
        return npc
    return counted


def _store(m, word, closure, hits, k, dynamic):
    from spikekal.isa.encoding import imm_s

    R, a, imm, size = m.regs, word >> 15 & 0x1F, imm_s(word), m.ram_size

    def counted():
        to_ram = ((R[a] + imm - RAM_BASE) & MASK32) < size
        try:
            npc = closure()
        except Halt as halt:     # the exit store retires
            if halt.retired:
                hits[k] += 1
                dynamic["host_store"] += 1
            raise
        hits[k] += 1
        dynamic["ram_store" if to_ram else "host_store"] += 1
        return npc
    return counted


def _nfu(m, instr, word, closure, hits, k, dynamic):
    R, a, b, nfu = m.regs, word >> 15 & 0x1F, word >> 20 & 0x1F, m.nfu
    extra = m.timing.nfu_extra

    def counted():
        rs1, rs2 = R[a], R[b]
        npc = closure()
        hits[k] += 1
        value, latency = m.last_nfu
        dynamic["nfu_stall"] += extra(latency)
        nfu_activity.count(nfu, instr, rs1, rs2, value, latency, dynamic)
        return npc
    return counted


def _csr(closure, hits, k):
    def counted():
        try:
            return closure()
        except NeedsInstret as request:
            finish = request.finish

            def counted_finish(instret):
                npc = finish(instret)
                hits[k] += 1
                return npc
            raise NeedsInstret(counted_finish) from None
    return counted


def _marked(counters: Counters, visits: set[int], taken: dict[int, Snapshot], closure):
    seen = [0]

    def marked():
        if seen[0] in visits:
            taken[seen[0]] = counters.snapshot()
        seen[0] += 1
        return closure()
    return marked
