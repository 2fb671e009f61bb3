"""The run loops: a fast one (closures only, counted in chunks) and a stepping one.

The fast loop is ``pc = code[pc]()`` inside ``for i in range(chunk)``; the loop index
tells how many instructions retired when a closure raises. A missing pc is
translated on the spot; CSR accesses come back through ``NeedsInstret``. The stepping
loop runs one instruction at a time, recording a commit row for each when tracing and
checking the cycle limit when there is one.
"""
from __future__ import annotations

from spikekal.isa.encoding import imm_i, imm_s
from spikekal.engines.iss.machine import MASK32
from spikekal.machine.outcome import Halt, Outcome, Reason
from spikekal.engines.iss.system import NeedsInstret
from spikekal.engines.iss.translate import translate
from spikekal.machine.outcome import DEFAULT_MAX_INSNS

CHUNK = 4096
_LOAD_SIZES = {"lb": 1, "lbu": 1, "lh": 2, "lhu": 2, "lw": 4}
_STORE_SIZES = {"sb": 1, "sh": 2, "sw": 4}


def run(m, max_insns: int = DEFAULT_MAX_INSNS, trace=None, max_cycles: int | None = None
        ) -> Outcome:
    """Run ``m`` until it halts or a limit is reached: ``max_insns`` retired instructions
    in total, or (when given) ``max_cycles`` timing-model cycles, checked at instruction
    boundaries: the run stops before the first instruction that would start at or after
    cycle ``max_cycles``.

    ``trace``, when given, receives one commit row per retired instruction
    (``spikekal.machine.trace.ROW_FIELDS`` order) through ``trace.append(row)``.
    """
    if trace is None and max_cycles is None:
        return _run_fast(m, max_insns)
    return _run_stepping(m, max_insns, trace, max_cycles)


def _outcome(m, halt: Halt, pc: int, instret: int) -> Outcome:
    m.pc, m.instret = pc, instret
    return Outcome(halt.reason, pc, instret, m.cycles_before(instret), code=halt.code,
                   word=m.fetch(pc), addr=None if halt.reason == Reason.EXIT else halt.addr,
                   detail=halt.detail)


def _limit(m, pc: int, instret: int, detail: str) -> Outcome:
    m.pc, m.instret = pc, instret
    return Outcome(Reason.LIMIT, pc, instret, m.cycles_before(instret), word=m.fetch(pc),
                   detail=detail)


def _run_fast(m, limit: int) -> Outcome:
    code, pc, done = m.code, m.pc, m.instret
    while done < limit:
        n = min(limit - done, CHUNK)
        i = 0
        try:
            for i in range(n):  # noqa: B007 - i counts what ran when a closure raises
                pc = code[pc]()
        except KeyError:
            if pc in code:  # a KeyError from inside an instruction is a bug, not a miss
                raise
            done += i
            translate(m, pc)
            continue
        except NeedsInstret as request:
            done += i
            try:
                pc = request.finish(done)
            except Halt as halt:
                return _outcome(m, halt, pc, done)
            done += 1
            continue
        except Halt as halt:
            return _outcome(m, halt, pc, done + i + halt.retired)
        done += n
    return _limit(m, pc, done, f"limit of {limit} instructions")


def _access(instr, word, regs):
    """(kind, address, size, store data) of a memory instruction, read before it runs."""
    if instr is None:
        return 0, 0, 0, 0
    if instr.unit == "load":
        return 1, (regs[word >> 15 & 0x1F] + imm_i(word)) & MASK32, _LOAD_SIZES[instr.name], 0
    if instr.unit == "store":
        size = _STORE_SIZES[instr.name]
        data = regs[word >> 20 & 0x1F] & ((1 << 8 * size) - 1)
        return 2, (regs[word >> 15 & 0x1F] + imm_s(word)) & MASK32, size, data
    return 0, 0, 0, 0


def _run_stepping(m, limit: int, trace, max_cycles: int | None) -> Outcome:
    """One instruction at a time, for commit traces and for the cycle limit."""
    code, regs, pc, done = m.code, m.regs, m.pc, m.instret
    cycle_limit = max_cycles if max_cycles is not None else 1 << 64
    while done < limit:
        cycle = m.cycles_before(done)
        if cycle >= cycle_limit:
            return _limit(m, pc, done, f"limit of {max_cycles} cycles")
        closure = code.get(pc) or translate(m, pc)
        instr, word = m.decoded.get(pc, (None, 0))
        if trace is not None:
            kind, addr, size, data = _access(instr, word, regs)
        m.last_nfu = (None, 0)
        try:
            try:
                npc = closure()
            except NeedsInstret as request:
                npc = request.finish(done)
        except Halt as halt:
            if halt.retired and trace is not None:
                trace.append(_row(instr, word, pc, regs, m, kind, addr, size, data, cycle))
            return _outcome(m, halt, pc, done + halt.retired)
        if trace is not None:
            trace.append(_row(instr, word, pc, regs, m, kind, addr, size, data, cycle))
        done += 1
        pc = npc
    return _limit(m, pc, done, f"limit of {limit} instructions")


def _row(instr, word, pc, regs, m, kind, addr, size, data, cycle):
    """One commit row: pc, insn, rd, rd value, mem kind/addr/size/data, nfu, latency, cycle."""
    rd = word >> 7 & 0x1F
    is_nfu = instr.unit == "nfu"
    writes = m.last_nfu[0] is not None if is_nfu else "rd" in instr.operands
    if not (writes and rd):
        rd = 0
    return (pc, word, rd, regs[rd], kind, addr, size, data, int(is_nfu),
            m.last_nfu[1] if is_nfu else 0, cycle)
