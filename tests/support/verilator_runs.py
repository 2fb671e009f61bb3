"""Helpers for the Verilator engine tests: skip without the tools, run an image on the
ISS (also in worker processes) and on Verilator, and assert two runs equal (trace rows,
cycles included, outcome, console, host trace) naming the first divergence and the seed."""
from __future__ import annotations

import io
import multiprocessing
from contextlib import contextmanager

import numpy as np
import pytest

from spikekal.engines.compare import compare_traces
from spikekal.errors import UserError
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
from spikekal.engines.iss import Machine, run as iss_run
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.machine.trace import TRACE_DTYPE, Trace


def require_verilator() -> None:
    """Skip the test when Verilator 5 or a C++ compiler is missing (say which)."""
    from spikekal.hw.verilator import tools

    try:
        tools.verilator()
        tools.compiler()
    except UserError as exc:
        pytest.skip(f"{exc} (.ci/run installs it)")


def on_iss(entry, segments, nfu: NFUConfig | None = NFUConfig(), *,
           ram_size: int = DEFAULT_RAM_SIZE, **limits):
    """(records, outcome, console, host trace) of the image on the ISS, default timing."""
    console, rows = bytearray(), list[tuple]()
    machine = Machine(ram_size, nfu=NFUModel(nfu) if nfu else None, console=console.append)
    machine.load(entry, segments)
    outcome = iss_run(machine, trace=rows, **limits)
    return np.array(rows, dtype=TRACE_DTYPE), outcome, bytes(console), machine.host_trace


def on_verilator(entry, segments, nfu: NFUConfig | None = NFUConfig(), *,
                 ram_size: int = DEFAULT_RAM_SIZE, **limits):
    """(records, outcome, console, host trace) of the image on the Verilator engine."""
    from spikekal.hw.verilator.model import run_program

    result = run_program(entry, segments, ram_size=ram_size, nfu=nfu, trace=True,
                         progress=io.StringIO(), **limits)
    return result.records, result.outcome, result.console, result.host_trace


def assert_same_run(a, b, label: str) -> None:
    """Two (records, outcome, console, host trace) equal; else the first divergence."""
    (rows_a, outcome_a, console_a, host_a), (rows_b, outcome_b, console_b, host_b) = a, b
    divergence = compare_traces(Trace(rows_a, has_cycles=True), Trace(rows_b, has_cycles=True))
    assert divergence is None, (
        f"{label}: first divergence at instruction {divergence.index}, field "
        f"{divergence.field}: {divergence.a} against {divergence.b}"
        + (f" (pc {int(rows_a['pc'][divergence.index]):#x})"
           if divergence.index < min(len(rows_a), len(rows_b)) else ""))
    assert outcome_a == outcome_b, label
    assert (console_a, list(host_a)) == (console_b, list(host_b)), label


def _prepare(job):
    """Worker: make program ``seed`` with ``maker`` and run it on the ISS."""
    maker, seed, nfu, ram_size = job
    entry, segments = maker(seed)
    return seed, entry, segments, on_iss(entry, segments, nfu, ram_size=ram_size)


@contextmanager
def iss_runs(maker, seeds, nfu: NFUConfig | None = NFUConfig(), ram_size: int = DEFAULT_RAM_SIZE):
    """(seed, entry, segments, ISS run) for each seed, made in two worker processes
    (generating, assembling and the ISS cost about three times the Verilator run), in
    order; ``maker(seed)`` gives (entry, segments) and must be a module-level function."""
    with multiprocessing.get_context("fork").Pool(2) as pool:
        yield pool.imap(_prepare, [(maker, seed, nfu, ram_size) for seed in seeds], chunksize=2)
