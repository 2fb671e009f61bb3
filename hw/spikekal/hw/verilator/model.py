"""Run programs on the compiled model: ``run_program`` (the API), ``simulate`` (the CLI's).

The model (``build.model_library``) is loaded into this process with ctypes, once per
configuration; a run creates a model instance with the program's RAM image and entry
point, runs it in chunks of cycles (so console lines appear as they are written and
Ctrl-C is seen between chunks) and drains its buffers after each: console bytes, host
trace words, commit-trace rows in ``spikekal.machine.trace.TRACE_DTYPE`` layout and their
Spike text lines, both made in C++. The halting (or stopped) retirement record comes
back raw and becomes the ISS's ``Outcome`` through ``spikekal.hw.core.retirement``,
as in the pysim engine: both RTL engines report a run with one piece of code.
"""
from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from spikekal.errors import UserError
from spikekal.hw.core.layouts import Retirement
from spikekal.hw.core.retirement import Retired, outcome
from spikekal.hw.soc import check_entry, ram_image
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
from spikekal.hw.verilator import tools
from spikekal.hw.verilator.build import ModelConfig, model_library
from spikekal.hw.verilator.export import words
from spikekal.machine.outcome import DEFAULT_MAX_INSNS
from spikekal.machine.outcome import Outcome, misaligned_entry
from spikekal.nfu.config import NFUConfig
from spikekal.machine.trace import TRACE_DTYPE, TraceWriter

CHUNK_CYCLES = 1 << 20            # cycles per call into the model, at most
NO_LIMIT = (1 << 64) - 1
RUNNING, HALTED, STOPPED = 0, 1, 2
WANT_ROWS, WANT_TEXT = 1, 2
RETIRE_WORDS = words(Retirement.size)


class _Status(ctypes.Structure):
    """``Status`` of harness.cpp."""

    _fields_ = [("cycle", ctypes.c_uint64), ("instret", ctypes.c_uint64),
                ("record_cycle", ctypes.c_uint64), ("state", ctypes.c_int32),
                ("record", ctypes.c_uint32 * RETIRE_WORDS),
                ("console", ctypes.c_void_p), ("console_len", ctypes.c_uint64),
                ("host_trace", ctypes.c_void_p), ("host_trace_len", ctypes.c_uint64),
                ("rows", ctypes.c_void_p), ("rows_len", ctypes.c_uint64),
                ("text", ctypes.c_void_p), ("text_len", ctypes.c_uint64)]


class Model:
    """A compiled model of one configuration, loaded into this process."""

    def __init__(self, config: ModelConfig, progress=None):
        self.config = config
        lib = ctypes.CDLL(str(model_library(config, progress)))
        self.tool = tools.in_use()          # which Verilator built it
        lib.sk_create.restype = ctypes.c_void_p
        lib.sk_create.argtypes = [ctypes.POINTER(ctypes.c_uint32), ctypes.c_uint32,
                                  ctypes.c_char_p]
        lib.sk_destroy.argtypes = [ctypes.c_void_p]
        lib.sk_run.argtypes = [ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64,
                               ctypes.c_uint64, ctypes.c_int]
        lib.sk_status.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Status)]
        lib.sk_clear.argtypes = [ctypes.c_void_p]
        if (lib.sk_retire_words(), lib.sk_row_size(), lib.sk_ram_words()) != (
                RETIRE_WORDS, TRACE_DTYPE.itemsize, config.ram_size // 4):
            raise RuntimeError(f"the model {lib._name} does not match the Python sources")
        self.lib = lib


_MODELS: dict[ModelConfig, Model] = {}


def model(config: ModelConfig, progress=None) -> Model:
    """The loaded model of ``config`` (built and loaded once per process); ``tools.in_use``
    names the Verilator that built it from now on."""
    if config not in _MODELS:
        _MODELS[config] = Model(config, progress)
    loaded = _MODELS[config]
    tools.note_in_use(loaded.tool)
    return loaded


@dataclass
class VerilatorRun:
    """A finished run: the ISS's ``Outcome``, the streams, and the simulation's size.

    ``cycles`` counts simulated clock cycles (pipeline fill and the halting
    retirement included, as ``PysimRun.cycles``); ``records`` is the commit trace
    (``TRACE_DTYPE``) when it was asked for; ``seconds`` the wall time of the
    simulated cycles alone, ``cpu_seconds`` the process time of the same.
    """

    outcome: Outcome
    console: bytes
    host_trace: list[int]
    cycles: int
    records: np.ndarray | None = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0


def run_program(entry: int, segments, *, ram_size: int = DEFAULT_RAM_SIZE,
                nfu: NFUConfig | None = NFUConfig(), lanes: int | None = None,
                max_insns: int = DEFAULT_MAX_INSNS, max_cycles: int | None = None,
                trace: bool = False, sink=None, console=None, waveform: str | None = None,
                progress=None) -> VerilatorRun:
    """Run the image ``(entry, segments)`` (``spikekal.toolchain.elf.load_image`` gives them) on
    the SoC with ``ram_size`` bytes of RAM and the NFU ``nfu`` (None: none; ``lanes``
    replaces its LANES), under the ISS's limits: stop before the first instruction
    that would start at or after cycle ``max_cycles``, or after ``max_insns``.

    ``trace`` keeps the commit trace as ``records``; ``sink(records, text)`` is called
    with each chunk's rows and their Spike text lines (``TraceWriter.extend``);
    ``console(byte)`` is called for each console byte, a line at a
    time; ``waveform`` is a VCD file to write (FST if it ends in ``.fst``). A
    misaligned entry point is the ISS's ``misaligned-fetch`` outcome at once.
    """
    if nfu is not None and lanes is not None:
        nfu = replace(nfu, lanes=lanes)
    if entry & 3:   # the core cannot be reset there (as the pysim engine)
        return VerilatorRun(misaligned_entry(entry), b"", [], 0)
    check_entry(entry, ram_size)
    image = np.frombuffer(ram_image(segments, ram_size), dtype="<u4")
    wave = _waveform_format(waveform)
    lib = model(ModelConfig(ram_size, nfu, wave), progress).lib
    want = (WANT_ROWS if trace or sink else 0) | (WANT_TEXT if sink else 0)
    status = _Status()
    chunks, console_bytes = [], bytearray()
    sim = lib.sk_create(image.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), entry,
                        waveform.encode() if waveform else None)
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        state = RUNNING
        while state == RUNNING:
            state = lib.sk_run(sim, CHUNK_CYCLES, max_insns,
                               NO_LIMIT if max_cycles is None else max_cycles, want)
            lib.sk_status(sim, ctypes.byref(status))
            if status.console_len:
                written = ctypes.string_at(status.console, status.console_len)
                console_bytes += written
                if console is not None:
                    for byte in written:
                        console(byte)
            if status.rows_len:
                raw = ctypes.string_at(status.rows, status.rows_len * TRACE_DTYPE.itemsize)
                rows = np.frombuffer(raw, dtype=TRACE_DTYPE)
                if trace:
                    chunks.append(rows)
                if sink is not None:
                    sink(rows, ctypes.string_at(status.text, status.text_len).decode())
            lib.sk_clear(sim)
        seconds = time.perf_counter() - start
        cpu_seconds = time.process_time() - cpu_start
        host_trace = np.ctypeslib.as_array(
            ctypes.cast(status.host_trace, ctypes.POINTER(ctypes.c_uint32)),
            (status.host_trace_len,)).tolist() if status.host_trace_len else []
    finally:
        lib.sk_destroy(sim)
    record = Retired.from_raw(int.from_bytes(bytes(status.record), "little"),
                              status.record_cycle)
    ended = outcome(record, status.instret, halted=state == HALTED, max_cycles=max_cycles)
    records = (np.concatenate(chunks) if chunks else np.zeros(0, TRACE_DTYPE)) if trace else None
    return VerilatorRun(ended, bytes(console_bytes), host_trace, status.cycle, records, seconds,
                        cpu_seconds)


def _waveform_format(path: str | None) -> str | None:
    """``"vcd"``/``"fst"`` for a waveform path (by suffix); checks it can be written."""
    if path is None:
        return None
    try:
        open(path, "w").close()
    except OSError as exc:
        raise UserError(f"--vcd {path}: cannot write the waveform: {exc.strerror}") from None
    return "fst" if Path(path).suffix.lower() == ".fst" else "vcd"


def simulate(entry: int, segments, *, ram_size: int, nfu: NFUConfig | None, max_insns: int,
             max_cycles: int | None = None, vcd: str | None = None, console=None,
             trace=None) -> tuple[Outcome, list[int]]:
    """Run a program image as ``spikekal sim --engine verilator`` does: (Outcome, host
    trace words), with the parameters of ``pysim_engine.simulate``. A ``TraceWriter``
    gets the rows and lines in chunks, any other ``trace`` one row tuple per
    instruction through ``append``."""
    writer = isinstance(trace, TraceWriter)
    result = run_program(entry, segments, ram_size=ram_size, nfu=nfu, max_insns=max_insns,
                         max_cycles=max_cycles, console=console, waveform=vcd,
                         trace=trace is not None and not writer,
                         sink=trace.extend if writer else None)
    if result.records is not None:
        for row in result.records.tolist():
            trace.append(row)
    return result.outcome, result.host_trace
