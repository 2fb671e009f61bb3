"""Run the SoC under Amaranth's simulator: retirements, console, trace and the halt.

One async testbench samples the SoC's outputs (the retirement record as one
integer, split into fields only when valid) until an instruction halts the run or a
limit is reached: every cycle when it must see every record (a commit trace), else
only the cycles with a console or trace write or a halt, sleeping through the rest.
``outcome`` turns the end of the run into the ISS's ``Outcome`` (the record's
meaning is in ``spikekal.hw.core.retirement``, shared with every RTL engine);
``simulate`` runs a program with explicit limits, for ``spikekal sim --engine pysim``.
"""
from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass, field

from amaranth.sim import Simulator

from spikekal.errors import UserError
from spikekal.hw.core.retirement import (HALT_MASK, HALT_OFFSET, TRAP_BIT, Retired,
                                         start_cycle, trace_row)
from spikekal.hw.core.retirement import outcome as record_outcome
from spikekal.hw.soc import SoC
from spikekal.machine.outcome import Outcome, misaligned_entry
from spikekal.nfu.config import NFUConfig

CLOCK_PERIOD = 1e-6
# ``spikekal sim --engine pysim`` stops here unless --max-cycles says otherwise: about
# three minutes at the engine's 5,000 cycles/s (docs/hardware.md), not days.
DEFAULT_MAX_CYCLES = 1_000_000
# Amaranth's simulator keeps every RAM word as a Python list entry twice (the memory's
# initial value and its state): 4 bytes of host memory per byte of RAM. At this limit,
# 1 GiB. The ISS takes any RAM size (one zeroed buffer: the system backs only the pages
# a program touches).
MAX_RAM_SIZE = 256 << 20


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
        console=None, host=None, stop=None, horizon=None, observer=None) -> PysimRun:
    """Simulate ``soc`` until it halts, ``stop(record)`` is true, or ``max_cycles`` cycles.

    ``vcd`` (a path or an open text file) receives a waveform of every signal.
    ``console(byte)`` is called for each console write as it happens, ``host(words)``
    with the host trace so far after each trace write (progress of long runs); ``stop`` sees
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
                halt = raw >> HALT_OFFSET & HALT_MASK
                if keep_retired or halt or stop is not None:
                    record = Retired.from_raw(raw, cycle)
                    if stop is not None and stop(record):
                        result.stopped = record
                        break
                    if keep_retired or halt:
                        result.retired.append(record)
                result.instret += not raw >> TRAP_BIT & 1
            if console_valid:
                result.console.append(byte)
                if console is not None:
                    console(byte)
            if trace_valid:
                result.trace.append(word)
                if host is not None:
                    host(result.trace)
            cycle += 1
            if raw & 1 and halt:
                result.halt = result.retired[-1]
                break
            if cycle >= max_cycles:
                break
        result.cycles = cycle
        result.seconds = time.perf_counter() - start
        result.cpu_seconds = time.process_time() - cpu_start

    sim = Simulator(soc if observer is None else observer.design)
    sim.add_clock(CLOCK_PERIOD)
    sim.add_testbench(testbench)
    if observer is not None:
        sim.add_testbench(observer.testbench, background=True)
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


def outcome(result: PysimRun, max_cycles: int | None = None) -> Outcome:
    """The run's ``Outcome``, as the ISS reports it (``retirement.outcome``)."""
    record = result.halt or result.stopped
    if record is None:
        raise RuntimeError(f"the run ended after {result.cycles} cycles without an outcome")
    return record_outcome(record, result.instret, halted=result.halt is not None,
                          max_cycles=max_cycles)


def simulate(entry: int, segments, *, ram_size: int, nfu: NFUConfig | None,
             max_insns: int, max_cycles: int | None = None, vcd: str | None = None,
             console=None, trace=None, host=None) -> tuple[Outcome, list[int]]:
    """Run a program image on the SoC: (Outcome, host trace words).

    ``segments`` are ``(addr, bytes)``; ``nfu`` the NFU's configuration (None: no
    NFU). Same limits as the ISS: stops before the first instruction that would start
    at or after ``max_cycles``, or after ``max_insns`` instructions. ``vcd`` is a file
    to write a waveform to; ``console(byte)`` sees each console byte as it is
    written; ``host(words)`` the host trace so far after each of its writes;
    ``trace.append(row)`` each commit-trace row. A misaligned entry point is
    the ISS's outcome for it.
    """
    if ram_size > MAX_RAM_SIZE:
        raise UserError(f"a RAM of {ram_size} bytes: the pysim engine takes at most "
                        f"{MAX_RAM_SIZE >> 20}M ({MAX_RAM_SIZE} bytes; Amaranth's simulator "
                        "holds every word, 4 bytes of memory per byte of RAM); use the iss "
                        "engine for a larger RAM")
    if entry & 3:  # the core cannot even be reset there; the ISS's outcome for it
        return misaligned_entry(entry), []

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
        left = max_insns - instret
        return left if max_cycles is None else min(left, max_cycles - cycle)

    with _open_vcd(vcd) as vcd_file:
        soc = SoC(entry, segments, ram_size=ram_size, nfu=nfu)
        result = run(soc, 1 << 62, vcd=vcd_file, keep_retired=False, console=console, host=host,
                     stop=stop, horizon=None if trace is not None else horizon)
    return outcome(result, max_cycles), result.trace


def _open_vcd(path: str | None):
    """The waveform file to write (a null context without one); UserError if it cannot
    be created, before any simulation."""
    if path is None:
        return nullcontext()
    try:
        return open(path, "w")
    except OSError as exc:
        raise UserError(f"--vcd {path}: cannot write the waveform: {exc.strerror}") from None
