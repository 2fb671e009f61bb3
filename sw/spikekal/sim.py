"""``spikekal sim``: run a program (ELF32 or raw image) on a simulation engine.

The program's console output goes to stdout as it is written; a summary goes to
stderr; the exit status is the program's exit code or the status of the halt reason
(docs/iss.md, "Outcomes and exit statuses"). Engines are looked up in ``ENGINES``:
``iss`` (the instruction-set simulator), ``pysim`` (the RTL SoC under Amaranth's
simulator, docs/core.md) and ``verilator`` (the same SoC compiled by Verilator),
imported only when chosen so the ISS never loads amaranth.
"""
from __future__ import annotations

import importlib
import sys

from spikekal.errors import UserError
from spikekal.memory_map import parse_ram_size

HELP = ("run a program on the ISS or the RTL (--engine pysim or verilator); "
        "exit status = program exit code")

# engine name -> "module:function"; the function is (args, entry, segments, console,
# trace) -> (Outcome, host trace words).
ENGINES = {"iss": "spikekal.sim:run_iss", "pysim": "spikekal.sim:run_pysim",
           "verilator": "spikekal.sim:run_verilator"}
# engines that simulate the RTL and so can write a waveform (--vcd)
RTL_ENGINES = ("pysim", "verilator")

# A RAM size is parsed the same way by every command (``spikekal asm --ram-size`` too).
parse_size = parse_ram_size


def add_arguments(parser) -> None:
    from spikekal.iss import DEFAULT_MAX_INSNS, DEFAULT_RAM_SIZE

    parser.add_argument("program", help="ELF32 RISC-V executable (or a raw image with --raw)")
    parser.add_argument("--raw", action="store_true",
                        help="PROGRAM is a raw binary image, loaded at 0x80000000 and run "
                             "from there")
    parser.add_argument("--engine", default="iss", choices=sorted(ENGINES),
                        help="simulation engine (default: iss)")
    parser.add_argument("--trace", metavar="FILE",
                        help="write the commit trace (Spike --log-commits format; '-' for "
                             "standard output, with --trace-format text)")
    parser.add_argument("--trace-format", choices=("text", "npz", "both"),
                        help="with --trace: text: FILE only; npz: structured array in FILE; "
                             "both (default): text in FILE and the array in FILE.npz")
    parser.add_argument("--max-insns", type=int, default=DEFAULT_MAX_INSNS, metavar="N",
                        help=f"stop after N retired instructions (default {DEFAULT_MAX_INSNS})")
    parser.add_argument("--max-cycles", type=int, default=None, metavar="N",
                        help="stop at the first instruction starting at or after cycle N "
                             "(ISS: timing-model cycles, equal to the core's)")
    parser.add_argument("--vcd", metavar="FILE",
                        help="write a waveform of the run (VCD, opens in GTKWave; FST if FILE "
                             "ends in .fst, verilator only); RTL engines only (--engine pysim "
                             "or verilator)")
    parser.add_argument("--ram-size", type=str, default=f"{DEFAULT_RAM_SIZE // 1024}K",
                        metavar="SIZE", help="RAM size at 0x80000000: bytes, 0x hex, or K/M/G "
                                             "(default 256K)")
    parser.add_argument("--lanes", type=int, default=None,
                        help="NFU LANES (1, 2, 4, 8): changes NFU latencies, not results")
    parser.add_argument("--host-trace", metavar="FILE",
                        help="write the words the program stored to the host trace port")


def _console():
    """A console sink writing each byte to stdout at once (unbuffered)."""
    out = sys.stdout.buffer

    def emit(byte: int) -> None:
        out.write(bytes((byte,)))
        out.flush()
    return emit


def make_nfu(lanes: int | None):
    """The golden NFU with the default configuration (and ``lanes`` when given)."""
    from dataclasses import replace

    from spikekal.nfu.config import NFUConfig
    from spikekal.nfu.golden import NFU

    config = NFUConfig() if lanes is None else replace(NFUConfig(), lanes=lanes)
    return NFU(config)


def run_iss(args, entry, segments, console, trace):
    """The ``iss`` engine: build a Machine, load the image, run it."""
    from spikekal.iss import Machine, run

    machine = Machine(parse_size(args.ram_size), nfu=make_nfu(args.lanes), console=console)
    machine.load(entry, segments)
    return run(machine, args.max_insns, trace, args.max_cycles), machine.host_trace


def run_pysim(args, entry, segments, console, trace):
    """The ``pysim`` engine: the RTL SoC under Amaranth's simulator, with the ISS's limits
    and a default cycle limit (``DEFAULT_MAX_CYCLES``: an endless loop ends in minutes)."""
    from spikekal.hw.pysim_engine import DEFAULT_MAX_CYCLES, simulate

    max_cycles = DEFAULT_MAX_CYCLES if args.max_cycles is None else args.max_cycles
    return simulate(entry, segments, ram_size=parse_size(args.ram_size),
                    nfu=make_nfu(args.lanes).config, max_insns=args.max_insns,
                    max_cycles=max_cycles, vcd=args.vcd, console=console, trace=trace)


def run_verilator(args, entry, segments, console, trace):
    """The ``verilator`` engine: the SoC compiled by Verilator (``spikekal.hw.verilator``)."""
    from spikekal.hw.verilator.model import simulate

    return simulate(entry, segments, ram_size=parse_size(args.ram_size),
                    nfu=make_nfu(args.lanes).config, max_insns=args.max_insns,
                    max_cycles=args.max_cycles, vcd=args.vcd, console=console, trace=trace)


def _engine(name: str):
    module_name, function = ENGINES[name].split(":")
    return getattr(importlib.import_module(module_name), function)


def _plan_outputs(args, outputs):
    """Check every output before the run (``spikekal.files``): the trace writer and the
    host-trace file; ``args.vcd`` becomes the temporary file the engine writes the
    waveform to. The traces and the waveform are kept when the run is interrupted,
    with what it did so far."""
    from spikekal.trace import TraceWriter

    if args.vcd is not None:         # the engine opens it itself (Verilator's harness does)
        args.vcd = outputs.add("--vcd", args.vcd, keep_on_interrupt=True, by_name=True).name
    host = (outputs.add("--host-trace", args.host_trace, "w").file
            if args.host_trace is not None else None)
    if args.trace is None:
        if args.trace_format is not None:
            raise UserError("--trace-format goes with --trace FILE (there is no trace to "
                            "write)")
        return None, host
    args.trace_format = args.trace_format or "both"
    if args.trace == "-" and args.trace_format != "text":
        raise UserError("--trace -: standard output takes only the text trace; add "
                        "--trace-format text")
    text = npz = None
    if args.trace_format in ("text", "both"):
        text = outputs.add("--trace", args.trace, "w", keep_on_interrupt=True).file
    if args.trace_format in ("npz", "both"):
        path = args.trace if args.trace_format == "npz" else args.trace + ".npz"
        npz = outputs.add("--trace", path, "wb", keep_on_interrupt=True).file
    return TraceWriter(text, npz), host


def _disassemble(word: int, pc: int) -> str:
    from spikekal.disasm import disassemble_word

    return disassemble_word(word, pc).replace("\t", " ")


def run(args) -> int:
    from spikekal.elf import load_image
    from spikekal.files import Outputs
    from spikekal.iss import DEFAULT_MAX_INSNS, RAM_BASE

    if args.max_insns < 0:
        raise UserError(f"--max-insns {args.max_insns}: must be 0 or more")
    if args.max_cycles is not None and args.max_cycles < 0:
        raise UserError(f"--max-cycles {args.max_cycles}: must be 0 or more")
    if args.vcd is not None and args.engine not in RTL_ENGINES:
        raise UserError(f"--vcd needs an RTL engine (--engine {' or '.join(RTL_ENGINES)}): "
                        f"the {args.engine} engine has no signals to record")
    ram_size = parse_size(args.ram_size)
    with Outputs(inputs=[args.program]) as outputs:
        trace, host = _plan_outputs(args, outputs)
        entry, segments = load_image(args.program, RAM_BASE, ram_size, raw=args.raw)
        try:
            outcome, host_trace = _engine(args.engine)(args, entry, segments, _console(), trace)
        except KeyboardInterrupt:
            if trace is not None:        # the instructions run so far, both forms alike
                trace.close()
            raise
        if trace is not None:
            trace.close(outcome, host_trace)
        if host is not None:
            host.write("".join(f"0x{w:08x}\n" for w in host_trace))
    sys.stdout.flush()
    default = (outcome.reason == "limit" and args.max_cycles is None
               and args.max_insns == DEFAULT_MAX_INSNS)
    print(f"spikekal sim: {outcome.message(_disassemble)}{_cpi(outcome)} [{_engine_name(args)}]"
          + (" (the default limit; --max-insns or --max-cycles sets another)" if default
             else ""), file=sys.stderr)
    return outcome.status


def _engine_name(args) -> str:
    """The engine as the summary names it; for verilator, which Verilator built the model
    (``verilator: Verilator 5.006 ... at /usr/bin/verilator``)."""
    if args.engine != "verilator":
        return args.engine
    from spikekal.hw.verilator.tools import in_use

    return f"verilator: {in_use()}" if in_use() else args.engine


def _cpi(outcome) -> str:
    """``, CPI x.xx`` (cycles per retired instruction) for the summary, when any retired."""
    return f", CPI {outcome.cycles / outcome.instret:.2f}" if outcome.instret else ""
