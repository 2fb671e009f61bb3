"""Benchmark: Verilator engine speed in simulated SoC cycles per second, and build time.

The workload is the pysim benchmark's loop (``spikekal.hw.pysim_bench.LOOP``: ALU,
load/store, load-use, multiply and taken-branch work) with more iterations, run
through ``run_program`` exactly as ``spikekal sim --engine verilator`` runs it, on the
SoC without and with the (idle) NFU at its default configuration, untraced and with
a commit trace (rows and Spike text made, as ``--trace`` does). Each run must exit
through the exit port after the loop's instruction count. ``bench_verilator`` is the
``spikekal bench verilator`` target; it also times one build of each model in a
fresh cache folder (``--build``), since a cached model costs nothing to reuse.
"""
from __future__ import annotations

import io
import os
import tempfile
import time

from spikekal.measurement import Measurement
from spikekal.toolchain.asm import assemble
from spikekal.hw.pysim_bench import LOOP, LOOP_BODY, LOOP_SETUP
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.hw.verilator.build import ModelConfig, model_library
from spikekal.hw.verilator.model import run_program
from spikekal.nfu.config import NFUConfig

BENCH_ITERATIONS = 400_000   # about 4M cycles: 1-4 s per run


def measure(iterations: int = BENCH_ITERATIONS, nfu: NFUConfig | None = None,
            traced: bool = False) -> dict:
    """Run the loop once; simulated cycles, instructions, CPI and cycles per wall and
    per CPU second of the simulated cycles (the model built and loaded beforehand)."""
    program = assemble([("bench.s", LOOP.format(iterations=iterations))], text_base=RAM_BASE)
    segments = [(s.addr, bytes(s.data)) for s in program.sections if s.data]
    lines = []

    def sink(records, text):
        lines.append(len(records))

    result = run_program(program.entry, segments, nfu=nfu, sink=sink if traced else None)
    # LOOP_SETUP counts ``li s0, N`` as one instruction; past 12 bits it is lui + addi
    expected = LOOP_BODY * iterations + LOOP_SETUP + (iterations >= 2048)
    outcome = result.outcome
    if (outcome.reason != "exit" or outcome.code or outcome.instret != expected
            or (traced and sum(lines) != expected)):
        raise RuntimeError(f"benchmark loop went wrong: {outcome}, {expected} instructions "
                           "expected")
    return {"cycles": result.cycles, "instructions": outcome.instret,
            "cpi": outcome.cycles / outcome.instret,
            "cycles_per_s": result.cycles / result.seconds,
            "cycles_per_cpu_s": result.cycles / result.cpu_seconds}


WORKLOADS = (("SoC loop", None, False), ("SoC + NFU loop", NFUConfig(), False),
             ("SoC traced", None, True), ("SoC + NFU, traced", NFUConfig(), True))


def build_seconds(nfu: NFUConfig | None) -> float:
    """Seconds to build the model from nothing (Verilog, Verilator, compiler) in a
    fresh cache folder."""
    saved = os.environ.get("SPIKEKAL_CACHE")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SPIKEKAL_CACHE"] = cache
        try:
            start = time.perf_counter()
            model_library(ModelConfig(DEFAULT_RAM_SIZE, nfu), progress=io.StringIO())
            return time.perf_counter() - start
        finally:
            if saved is None:
                del os.environ["SPIKEKAL_CACHE"]
            else:
                os.environ["SPIKEKAL_CACHE"] = saved


def bench_verilator(repeat: int = 5, build: bool = False) -> list[Measurement]:
    """``spikekal bench verilator``: simulated cycles per wall and per CPU second of each
    workload, one sample per repetition (the workloads interleaved, so a slow stretch
    of a shared machine spreads over all of them), the loop's CPI, and with ``build``
    the build time of each model from nothing."""
    for _, nfu, _ in WORKLOADS:   # build (or find) and load the models first
        measure(10, nfu)
    runs: dict[str, list] = {name: [] for name, _, _ in WORKLOADS}
    for _ in range(repeat):
        for name, nfu, traced in WORKLOADS:
            runs[name].append(measure(BENCH_ITERATIONS, nfu, traced))
    results = []
    for name, samples in runs.items():
        results.append(Measurement(name, "cycles/s", [run["cycles_per_s"] for run in samples]))
        results.append(Measurement(f"{name}, CPU time", "cycles/CPU-s",
                                   [run["cycles_per_cpu_s"] for run in samples]))
    results.append(Measurement("loop CPI", "cycles/instruction",
                               [run["cpi"] for run in samples]))
    if build:
        for label, nfu in (("build, SoC", None), ("build, SoC + NFU", NFUConfig())):
            results.append(Measurement(label, "s", [build_seconds(nfu)]))
    return results
