"""Benchmark: pysim speed of the SoC in simulated cycles per second, and the loop's CPI.

``python -m spikekal.hw.pysim_bench [--iterations N] [--repeat R] [--nfu] [--traced]``
runs a loop of ALU, load/store, load-use, multiply and taken-branch work on the SoC
with the default 256 KiB RAM (and the NFU attached, idle, with ``--nfu``) and
prints, per repetition, cycles, instructions, CPI and cycles/s (wall and process
time; elaboration and start-up excluded and reported apart). The engine runs as
``spikekal sim --engine pysim`` does: sleeping through quiet cycles, or with
``--traced`` sampling every cycle and making its commit-trace row (``--trace``).
``bench_pysim`` is the ``spikekal bench pysim`` target. Each run must exit through
the exit port after the loop's instruction count, so a broken core cannot be timed.
"""
from __future__ import annotations

import argparse
import time

from spikekal.measurement import Measurement
from spikekal.toolchain.asm import assemble
from spikekal.hw.core.layouts import Halt
from spikekal.hw.core.retirement import trace_row
from spikekal.hw.pysim_engine import outcome, run
from spikekal.hw.soc import SoC
from spikekal.machine.memory_map import RAM_BASE
from spikekal.nfu.config import NFUConfig

LOOP = """
    li s0, {iterations}
    la s1, data
loop:
    addi t0, t0, 3
    sw t0, 0(s1)
    lw t1, 0(s1)
    add t2, t1, t0
    mul t3, t2, t0
    xor t4, t3, t2
    addi s0, s0, -1
    bnez s0, loop
    li t5, 0x10000004
    sw zero, 0(t5)
    .data
data: .word 0
"""
LOOP_BODY = 8     # instructions per iteration
LOOP_SETUP = 6    # li s0, la s1 (2), li t5 (2), the exit store


def measure(iterations: int = 2000, nfu: NFUConfig | None = None,
            traced: bool = False) -> dict:
    """Run the loop once (on a SoC with an NFU of config ``nfu``, if given; ``traced``:
    a commit-trace row per instruction); simulated cycles, instructions, CPI (the
    outcome's cycles per instruction, as ``spikekal sim`` reports it), start-up time
    and simulation speed."""
    program = assemble([("bench.s", LOOP.format(iterations=iterations))], text_base=RAM_BASE)
    segments = [(s.addr, bytes(s.data)) for s in program.sections if s.data]
    rows = []

    def trace(record) -> bool:
        rows.append(trace_row(record))
        return False

    start = time.perf_counter()
    soc = SoC(program.entry, segments, nfu=nfu)
    result = run(soc, 100 * iterations + 1000, keep_retired=False,
                 stop=trace if traced else None)
    total = time.perf_counter() - start
    expected = LOOP_BODY * iterations + LOOP_SETUP
    if (result.halt is None or result.halt.halt != Halt.EXIT or result.halt.halt_value
            or result.instret != expected or (traced and len(rows) != expected)):
        raise RuntimeError(f"benchmark loop went wrong: {result.halt}, {result.instret} "
                           f"instructions retired, {expected} expected")
    return {
        "cycles": result.cycles,
        "instructions": result.instret,
        "cpi": outcome(result).cycles / result.instret,
        "startup_s": total - result.seconds,
        "cycles_per_s": result.cycles / result.seconds,
        "cycles_per_cpu_s": result.cycles / result.cpu_seconds,
    }


def bench_pysim(repeat: int = 5) -> list[Measurement]:
    """``spikekal bench pysim``: simulated SoC cycles per wall second and per CPU second
    (which a shared machine's load disturbs less) without and with the (idle) NFU, and
    with the NFU and a commit trace, one sample per repetition, and the loop's CPI."""
    results = []
    for name, nfu, traced in (("SoC loop", None, False), ("SoC + NFU loop", NFUConfig(), False),
                              ("SoC + NFU, traced", NFUConfig(), True)):
        runs = [measure(BENCH_ITERATIONS, nfu, traced) for _ in range(repeat)]
        results.append(Measurement(name, "cycles/s", [run["cycles_per_s"] for run in runs]))
        results.append(Measurement(f"{name}, CPU time", "cycles/CPU-s",
                                   [run["cycles_per_cpu_s"] for run in runs]))
        results.append(Measurement(f"{name} CPI", "cycles/instruction",
                                   [run["cpi"] for run in runs]))
    return results


BENCH_ITERATIONS = 2000   # about 20,000 cycles: 3-5 s per run at pysim speed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--nfu", action="store_true", help="attach the NFU (default config)")
    parser.add_argument("--traced", action="store_true",
                        help="sample every cycle and make a commit-trace row per instruction")
    args = parser.parse_args(argv)
    for _ in range(args.repeat):
        m = measure(args.iterations, NFUConfig() if args.nfu else None, args.traced)
        print(f"{m['cycles']} cycles, {m['instructions']} instructions, CPI {m['cpi']:.3f}, "
              f"start-up {m['startup_s']:.2f} s, {m['cycles_per_s']:.0f} cycles/s "
              f"({m['cycles_per_cpu_s']:.0f} per CPU second)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
