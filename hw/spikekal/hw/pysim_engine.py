"""Run the SoC under Amaranth's simulator: retirements, console, trace and the halt.

One async testbench samples the SoC's outputs (the retirement record as one
integer, decoded only when valid) until an instruction halts the run or a limit is
reached: every cycle when it must see every record (a commit trace), else only the
cycles with a console or trace write or a halt, sleeping through the rest.
``trace_row`` turns records into commit-trace rows, ``outcome`` the end of the run
into the ISS's ``Outcome``; ``simulate`` is the ``spikekal sim --engine pysim``
entry point.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from amaranth.sim import Simulator

from spikekal.hw.core.layouts import PIPELINE_FILL, Halt, Retirement
from spikekal.isa.table import CSRS, decode
from spikekal.iss.outcome import Outcome
from spikekal.hw.soc import SoC
from spikekal.trace import MEM_LOAD, MEM_NONE, MEM_STORE

CLOCK_PERIOD = 1e-6
# ``spikekal sim --engine pysim`` stops here unless --max-cycles says otherwise: about
# three minutes at the engine's 5,000 cycles/s (docs/hardware.md).
DEFAULT_MAX_CYCLES = 1_000_000
_FIELDS = [(name, Retirement[name].offset, (1 << Retirement[name].width) - 1)
           for name in Retirement.members]
_HALT_OFFSET = Retirement["halt"].offset
_HALT_MASK = (1 << Retirement["halt"].width) - 1
_TRAP_OFFSET = Retirement["trap"].offset


@dataclass(frozen=True)
class Retired:
    """One retirement-port record (fields of ``layouts.Retirement``; ``halt`` a ``Halt``)."""

    order: int
    pc: int
    insn: int
    trap: int
    halt: Halt
    halt_value: int
    rd_addr: int
    rd_wdata: int
    mem_addr: int
    mem_rmask: int
    mem_wmask: int
    mem_rdata: int
    mem_wdata: int
    unit_wait: int
    cycle: int          # the cycle in which it retired (memory/writeback stage)

    @classmethod
    def from_raw(cls, raw: int, cycle: int) -> "Retired":
        """Decode the retirement port's bits sampled in ``cycle``."""
        values = {name: raw >> offset & mask for name, offset, mask in _FIELDS}
        del values["valid"]
        values["halt"] = Halt(values["halt"])
        return cls(**values, cycle=cycle)


@dataclass
class PysimRun:
    """The end of a pysim run: the halting record (None at the cycle limit) and streams.

    ``instret`` counts retirements without a trap; ``cycles`` runs to the halting
    retirement inclusive. ``seconds``/``cpu_seconds``: wall and process time of the
    simulated cycles alone (from the first cycle on, after elaboration).
    """

    cycles: int
    halt: Retired | None
    instret: int = 0
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    stopped: Retired | None = None
    retired: list[Retired] = field(default_factory=list)
    console: bytearray = field(default_factory=bytearray)
    trace: list[int] = field(default_factory=list)


def run(soc: SoC, max_cycles: int, *, vcd=None, keep_retired: bool = True,
        console=None, stop=None, horizon=None) -> PysimRun:
    """Simulate ``soc`` until it halts, ``stop(record)`` is true, or ``max_cycles`` cycles.

    ``vcd`` (a path or an open text file) receives a waveform of every signal.
    ``console(byte)`` is called for each console write as it happens; ``stop`` sees
    every retirement record first (a record it stops at is not kept and its console
    byte is not printed; ``result.stopped`` is that record); ``keep_retired`` False
    keeps only the halting record (for long runs), and then, unless ``stop`` is
    given without ``horizon``, the testbench sleeps through quiet cycles (see
    ``_quiet``): ``horizon(cycle, instret)`` is how many cycles from ``cycle`` on
    ``stop`` is sure to return false, and ``stop`` is not shown those records.
    """
    result = PysimRun(cycles=0, halt=None)
    watched = (soc.retire.as_value(), soc.console_valid, soc.console_data, soc.trace_valid,
               soc.trace_data)
    may_sleep = not keep_retired and (stop is None or horizon is not None)

    async def testbench(ctx):
        cycle = 0
        start, cpu_start = time.perf_counter(), time.process_time()
        while True:
            if may_sleep:
                quiet = max_cycles - cycle if horizon is None else min(
                    max_cycles - cycle, horizon(cycle, result.instret))
                if quiet > _MIN_SLEEP:
                    cycle = await _quiet(ctx, soc, quiet - 2)
                    result.instret = ctx.get(soc.retire.order)
            # each sample holds the values during the cycle that the tick ends
            _, _, raw, console_valid, byte, trace_valid, word = await ctx.tick().sample(
                *watched)
            if raw & 1:
                halt = raw >> _HALT_OFFSET & _HALT_MASK
                if keep_retired or halt or stop is not None:
                    record = Retired.from_raw(raw, cycle)
                    if stop is not None and stop(record):
                        result.stopped = record
                        break
                    if keep_retired or halt:
                        result.retired.append(record)
                result.instret += not raw >> _TRAP_OFFSET & 1
            if console_valid:
                result.console.append(byte)
                if console is not None:
                    console(byte)
            if trace_valid:
                result.trace.append(word)
            cycle += 1
            if raw & 1 and halt:
                result.halt = result.retired[-1]
                break
            if cycle >= max_cycles:
                break
        result.cycles = cycle
        result.seconds = time.perf_counter() - start
        result.cpu_seconds = time.process_time() - cpu_start

    sim = Simulator(soc)
    sim.add_clock(CLOCK_PERIOD)
    sim.add_testbench(testbench)
    if vcd:
        with sim.write_vcd(vcd):
            sim.run()
    else:
        sim.run()
    return result


# Sleeping costs a trigger set-up; below this many cycles sampling each is cheaper.
_MIN_SLEEP = 8


async def _quiet(ctx, soc: SoC, cycles: int) -> int:
    """Sleep through at most ``cycles`` cycles in which the engine has nothing to do
    (no console or trace write, no halt), waking in the cycle where one appears; the
    index of the cycle it wakes in. Resuming the testbench every cycle costs about as
    much as simulating a sixth of the SoC, so quiet stretches are slept through.

    It does not sleep while a console or trace write or the halting record is
    showing: the signals that wake it would not change again (a second write in the
    next cycle, a halt that came in the same clock edge as the end of a write)."""
    if ctx.get(soc.console_valid) or ctx.get(soc.trace_valid) or ctx.get(soc.core.halted):
        return ctx.get(soc.cycles)
    await ctx.changed(soc.console_valid, soc.trace_valid, soc.core.halted).delay(
        cycles * CLOCK_PERIOD)
    return ctx.get(soc.cycles)


# The outcome reason (``spikekal.iss.outcome.REASONS``) of each halt.
OUTCOME_REASONS = {
    Halt.EXIT: "exit", Halt.ECALL_EXIT: "exit", Halt.ECALL: "ecall", Halt.EBREAK: "ebreak",
    Halt.ILLEGAL: "illegal", Halt.MISALIGNED_FETCH: "misaligned-fetch",
    Halt.MISALIGNED_LOAD: "misaligned-access", Halt.MISALIGNED_STORE: "misaligned-access",
    Halt.BUS_ERROR_FETCH: "bus-error", Halt.BUS_ERROR_LOAD: "bus-error",
    Halt.BUS_ERROR_STORE: "bus-error",
}

def start_cycle(record: Retired) -> int:
    """Cycles before the instruction (its cycle CSR read), the ISS's ``cycle``."""
    return record.cycle - 1 - PIPELINE_FILL - record.unit_wait


def trace_row(record: Retired) -> tuple:
    """The commit-trace row (``spikekal.trace.ROW_FIELDS``) of a retired, non-trapping record.

    ``cycle`` is the ISS convention, cycles before the instruction (what its cycle CSR
    read returns): it retired in cycle c, so it left execute in c - 1, where the
    counter reads c - 1 - PIPELINE_FILL, after waiting ``unit_wait`` cycles on its
    unit. An NFU instruction's latency is that wait: accepted in its first execute
    cycle, its result comes ``latency`` cycles later (docs/hardware.md).
    """
    if record.mem_wmask:
        mem, mask, data = MEM_STORE, record.mem_wmask, record.mem_wdata
    elif record.mem_rmask:
        mem, mask, data = MEM_LOAD, record.mem_rmask, 0
    else:
        mem, mask, data = MEM_NONE, 0, 0
    row = decode(record.insn)
    nfu = int(row is not None and row.unit == "nfu")
    return (record.pc, record.insn, record.rd_addr, record.rd_wdata, mem,
            record.mem_addr if mem else 0, bin(mask).count("1"), data, nfu,
            record.unit_wait if nfu else 0,
            start_cycle(record))


def outcome(result: PysimRun, max_cycles: int | None = None) -> Outcome:
    """The run's ``Outcome``, as the ISS reports it (docs/iss.md; cycles: cycles before
    the next instruction, i.e. before the halting one unless it retired)."""
    record = result.halt or result.stopped
    if record is None:
        raise RuntimeError(f"the run ended after {result.cycles} cycles without an outcome")
    cycles = start_cycle(record)
    if result.halt is None:
        detail = (f"limit of {max_cycles} cycles" if max_cycles is not None
                  and cycles >= max_cycles else f"limit of {result.instret} instructions")
        return Outcome("limit", record.pc, result.instret, cycles, word=record.insn,
                       detail=detail)
    halt, value = record.halt, record.halt_value
    reason = OUTCOME_REASONS[halt]
    word = None if halt == Halt.BUS_ERROR_FETCH else record.insn
    if reason == "exit":
        return Outcome(reason, record.pc, result.instret, cycles + (not record.trap),
                       code=value, word=word)
    addr = value if halt in _ADDRESS_HALTS else None
    return Outcome(reason, record.pc, result.instret, cycles, word=word, addr=addr,
                   detail=_detail(record))


_ADDRESS_HALTS = (Halt.MISALIGNED_FETCH, Halt.MISALIGNED_LOAD, Halt.MISALIGNED_STORE,
                  Halt.BUS_ERROR_FETCH, Halt.BUS_ERROR_LOAD, Halt.BUS_ERROR_STORE)


def _detail(record: Retired) -> str:
    """The ISS's detail text for a trap (spikekal.iss: machine, system, translate)."""
    halt, insn = record.halt, record.insn
    if halt == Halt.ECALL:
        return f"a7 = {record.halt_value}"
    if halt == Halt.MISALIGNED_FETCH:
        return "target not 4-byte aligned"
    if halt == Halt.BUS_ERROR_FETCH:
        return "instruction fetch outside RAM"
    if halt in (Halt.MISALIGNED_LOAD, Halt.BUS_ERROR_LOAD):
        return f"{1 << (insn >> 12 & 3)}-byte load"
    if halt in (Halt.MISALIGNED_STORE, Halt.BUS_ERROR_STORE):
        return f"{1 << (insn >> 12 & 3)}-byte store"
    if halt == Halt.ILLEGAL:
        row = decode(insn)
        if row is not None and row.unit == "csr":
            csr = insn >> 20
            if csr not in CSRS.values():
                return f"CSR {csr:#05x} not implemented"
            return f"write to read-only CSR {csr:#05x}"
        if row is not None and row.unit == "nfu":
            return "no NFU attached to this machine"
    return ""


def simulate(args, entry, segments, console, trace):
    """The ``pysim`` engine of ``spikekal sim`` (``spikekal.sim.ENGINES`` interface).

    Same limits as the ISS: stops before the first instruction that would start at
    or after ``--max-cycles`` (default DEFAULT_MAX_CYCLES: an endless loop ends in
    minutes, not days), or after ``--max-insns`` instructions; ``args.vcd``, an open
    text file (``spikekal sim`` checks and opens it), receives a waveform; a
    misaligned entry point is the ISS's ``misaligned-fetch`` outcome. Returns
    (Outcome, host trace).
    """
    from spikekal.sim import make_nfu, parse_size

    if entry & 3:  # the core cannot even be reset there; the ISS's outcome for it
        return Outcome("misaligned-fetch", entry, 0, 0, addr=entry,
                       detail="pc not 4-byte aligned"), []
    ram_size = parse_size(args.ram_size)
    golden = make_nfu(args.lanes)
    max_cycles = DEFAULT_MAX_CYCLES if args.max_cycles is None else args.max_cycles
    max_insns = args.max_insns

    def stop(record: Retired) -> bool:
        # order = instructions before this one (none of them trapped: a trap halts)
        if record.order >= max_insns or (max_cycles is not None
                                         and start_cycle(record) >= max_cycles):
            return True
        if not record.trap and trace is not None:
            trace.append(trace_row(record))
        return False

    def horizon(cycle: int, instret: int) -> int:
        # at most one retirement per cycle, and one retiring in cycle c started before it
        return min(max_insns - instret, max_cycles - cycle)

    soc = SoC(entry, segments, ram_size=ram_size, nfu=golden.config)
    result = run(soc, 1 << 62, vcd=getattr(args, "vcd", None), keep_retired=False,
                 console=console, stop=stop, horizon=None if trace is not None else horizon)
    return outcome(result, max_cycles), result.trace
