"""One way to run a program image on any engine: ``simulate(entry, segments, engine=...)``.

``iss`` is the instruction-set simulator (``spikekal.engines.iss``); ``pysim`` and
``verilator`` run the RTL SoC (``spikekal.hw``) under Amaranth's simulator or compiled
by Verilator, imported only when chosen, so a run on the ISS never loads Amaranth. Every
engine takes the same limits and sinks and ends in the same ``Outcome``
(``spikekal.machine.outcome``): the same program gives the same result whichever ran it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from spikekal.errors import UserError
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
from spikekal.machine.outcome import DEFAULT_MAX_INSNS, Outcome
from spikekal.nfu.config import NFUConfig

ENGINES = ("iss", "pysim", "verilator")
RTL_ENGINES = ("pysim", "verilator")      # the engines with signals, so a waveform (vcd)


@dataclass
class Simulation:
    """How a run ended and the words the program wrote to the host trace port."""

    engine: str
    outcome: Outcome
    host_trace: list[int]
    tool: str = ""          # what simulated it, where it says more than the engine's name


def simulate(entry: int, segments, *, engine: str = "iss", ram_size: int = DEFAULT_RAM_SIZE,
             nfu: NFUConfig = NFUConfig(), max_insns: int = DEFAULT_MAX_INSNS,
             max_cycles: int | None = None, vcd: str | None = None,
             console: Callable[[int], None] | None = None, trace=None,
             host: Callable[[list[int]], None] | None = None, activity=None) -> Simulation:
    """Run the image ``(entry, segments)`` (``spikekal.toolchain.elf.load_image`` gives
    them) on ``engine`` with ``ram_size`` bytes of RAM and the NFU ``nfu``.

    Limits, as on every engine: stop after ``max_insns`` instructions, or before the first
    that would start at or after cycle ``max_cycles`` (the ISS counts its timing model's
    cycles, equal to the core's). Sinks: ``console(byte)`` for each console byte;
    ``trace`` a ``TraceWriter`` or a list that gets every commit-trace row; ``host(words)``
    the host trace so far after each write to it (pysim only: the progress of a slow
    run); ``vcd`` a waveform file (an RTL engine only); ``activity`` the ISS's activity
    counters (``engines.iss.activity.Counters``, the ISS only: its counts are exact against
    the RTL's, the energy model's input).
    """
    if engine not in ENGINES:
        raise UserError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if vcd is not None and engine not in RTL_ENGINES:
        raise UserError(f"a waveform needs an RTL engine ({' or '.join(RTL_ENGINES)}): the "
                        f"{engine} engine has no signals to record")
    if activity is not None and engine != "iss":
        raise UserError(f"activity counts are the ISS's; the {engine} engine keeps none")
    if max_insns < 0 or (max_cycles is not None and max_cycles < 0):
        raise UserError(f"the limits must be 0 or more, got {max_insns} instructions and "
                        f"{max_cycles} cycles")
    if engine == "iss":
        outcome, words = _on_iss(entry, segments, ram_size, nfu, max_insns, max_cycles,
                                 console, trace, activity)
    elif engine == "pysim":
        from spikekal.hw.pysim_engine import simulate as on_pysim

        outcome, words = on_pysim(entry, segments, ram_size=ram_size, nfu=nfu,
                                  max_insns=max_insns, max_cycles=max_cycles, vcd=vcd,
                                  console=console, trace=trace, host=host)
    else:
        from spikekal.hw.verilator.model import simulate as on_verilator

        from spikekal.hw.verilator.tools import in_use

        outcome, words = on_verilator(entry, segments, ram_size=ram_size, nfu=nfu,
                                      max_insns=max_insns, max_cycles=max_cycles, vcd=vcd,
                                      console=console, trace=trace)
        return Simulation(engine, outcome, list(words), in_use())
    return Simulation(engine, outcome, list(words))


def _on_iss(entry, segments, ram_size, nfu, max_insns, max_cycles, console, trace, activity):
    from spikekal.engines.iss import Machine, run
    from spikekal.nfu.semantics import NFUModel

    machine = Machine(ram_size, nfu=NFUModel(nfu), console=console, activity=activity)
    machine.load(entry, segments)
    return run(machine, max_insns, trace, max_cycles), machine.host_trace
