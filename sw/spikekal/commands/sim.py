"""``spikekal sim``: run a program (ELF32 or raw image) on a simulation engine
(``spikekal.engines.simulate``: the ISS, or the RTL under pysim or Verilator).

The program's console output goes to stdout as it is written; a summary goes to
stderr; the exit status is the program's exit code or the status of the halt reason
(docs/iss.md, "Outcomes and exit statuses"). pysim stops at ``DEFAULT_MAX_CYCLES``
unless told otherwise, so an endless loop ends in minutes, not days.
"""
from __future__ import annotations

import sys

from spikekal.engines.simulate import ENGINES, RTL_ENGINES
from spikekal.errors import UserError
from spikekal.machine.memory_map import parse_ram_size

HELP = ("run a program on the ISS or the RTL (--engine pysim or verilator); "
        "exit status = program exit code")



def add_arguments(parser) -> None:
    from spikekal.machine.outcome import DEFAULT_MAX_INSNS
    from spikekal.machine.memory_map import DEFAULT_RAM_SIZE

    parser.add_argument("program", help="ELF32 RISC-V executable (or a raw image with --raw)")
    parser.add_argument("--raw", action="store_true",
                        help="PROGRAM is a raw binary image, loaded at 0x80000000 and run "
                             "from there")
    parser.add_argument("--engine", default="iss", choices=ENGINES,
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


def nfu_config(lanes: int | None):
    """The NFU configuration of ``--lanes`` (the default one when not given)."""
    from dataclasses import replace

    from spikekal.nfu.config import NFUConfig

    return NFUConfig() if lanes is None else replace(NFUConfig(), lanes=lanes)


def _plan_outputs(args, outputs):
    """Check every output before the run (``spikekal.files``): the trace writer and the
    host-trace file; (trace writer, host-trace file, the temporary file the engine writes
    the waveform to). The traces and the waveform are kept when the run is interrupted,
    with what it did so far."""
    from spikekal.machine.trace import TraceWriter

    vcd = None
    if args.vcd is not None:         # the engine opens it itself (Verilator's harness does)
        vcd = outputs.add("--vcd", args.vcd, keep_on_interrupt=True, by_name=True).name
    host = (outputs.add("--host-trace", args.host_trace, "w").file
            if args.host_trace is not None else None)
    if args.trace is None:
        if args.trace_format is not None:
            raise UserError("--trace-format goes with --trace FILE (there is no trace to "
                            "write)")
        return None, host, vcd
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
    return TraceWriter(text, npz), host, vcd


def _disassemble(word: int, pc: int) -> str:
    from spikekal.toolchain.disasm import disassemble_word

    return disassemble_word(word, pc).replace("\t", " ")


def run_command(args) -> int:
    from spikekal.api import simulate
    from spikekal.files import Outputs
    from spikekal.toolchain.elf import load_image
    from spikekal.machine.outcome import DEFAULT_MAX_INSNS
    from spikekal.machine.memory_map import RAM_BASE

    if args.max_insns < 0:
        raise UserError(f"--max-insns {args.max_insns}: must be 0 or more")
    if args.max_cycles is not None and args.max_cycles < 0:
        raise UserError(f"--max-cycles {args.max_cycles}: must be 0 or more")
    if args.vcd is not None and args.engine not in RTL_ENGINES:
        raise UserError(f"--vcd needs an RTL engine (--engine {' or '.join(RTL_ENGINES)}): "
                        f"the {args.engine} engine has no signals to record")
    ram_size = parse_ram_size(args.ram_size)
    if args.engine == "pysim" and args.max_cycles is None:
        from spikekal.hw.pysim_engine import DEFAULT_MAX_CYCLES

        max_cycles = DEFAULT_MAX_CYCLES
    else:
        max_cycles = args.max_cycles
    with Outputs(inputs=[args.program]) as outputs:
        trace, host, vcd = _plan_outputs(args, outputs)
        entry, segments = load_image(args.program, RAM_BASE, ram_size, raw=args.raw)
        try:
            run = simulate(entry, segments, engine=args.engine, ram_size=ram_size,
                           nfu=nfu_config(args.lanes), max_insns=args.max_insns,
                           max_cycles=max_cycles, vcd=vcd, console=_console(), trace=trace)
        except KeyboardInterrupt:
            if trace is not None:        # the instructions run so far, both forms alike
                trace.close()
            raise
        outcome, host_trace = run.outcome, run.host_trace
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
