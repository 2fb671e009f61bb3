"""The Verilator engine against the ISS and pysim (slow suite: one compiled model, the SoC
with the default NFU and 256 KiB RAM, built once and kept in the user cache; built from
nothing it takes about a minute, more than the default suite can afford).

Every comparison is of whole runs: commit rows (``cycle`` included), outcome, console
and host trace. The ISS runs with its default timing model (the core's cycle model),
so equal rows mean the compiled RTL retires the same instructions in the same cycles.
"""
import re

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.toolchain.elf import load_image
from spikekal.hw.core.retirement import trace_row
from spikekal.hw.pysim_engine import outcome as pysim_outcome
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.machine.outcome import Cause
from spikekal.nfu.config import NFUConfig
from spikekal.engines.simulate import simulate
from spikekal.machine.trace import TRACE_DTYPE, format_row
from tests.support.core_asm import EXIT, TEST_RAM, image, run_asm
from tests.support.isa_suite import SUITE_FILE
from tests.support.random_programs import random_program
from tests.support.soc_cases import (
    ENGINE_CASES,
    HALTS,
    NFU_PROGRAM,
    PRINT_AFTER,
    PROGRAMS,
)
from tests.support.verilator_runs import assert_same_run, on_iss, on_verilator

pytestmark = [pytest.mark.usefixtures("verilator"),
              pytest.mark.slow]     # a model built from nothing takes about a minute


def test_isa_suite_through_the_cli_equals_the_iss(tmp_path, capfd):
    program = tmp_path / "isa_suite.elf"
    assert main(["asm", str(SUITE_FILE), "-o", str(program)]) == 0
    summaries = {}
    for engine in ("iss", "verilator"):
        status = main(["sim", str(program), "--engine", engine, "--trace",
                       str(tmp_path / f"{engine}.log")])
        out, err = capfd.readouterr()
        assert (status, out) == (0, ""), f"{engine}: {err}"   # exit code = failing check
        summaries[engine] = re.sub(rf" \[{engine}(: [^]]*)?\]$", "", err.splitlines()[-1])
    assert summaries["iss"] == summaries["verilator"]
    # the C++ harness writes the same Spike text, byte for byte, and the same npz rows
    iss_text, verilator_text = ((tmp_path / f"{e}.log").read_bytes() for e in ("iss", "verilator"))
    assert verilator_text == iss_text and iss_text.count(b"\n") > 2000
    assert main(["compare", str(tmp_path / "iss.log.npz"),
                 str(tmp_path / "verilator.log.npz")]) == 0


@pytest.mark.parametrize("name", ["matrix", "nfu_demo"])
def test_c_example_equals_the_iss(gcc, tmp_path, name):
    entry, segments = load_image(gcc.example(tmp_path, name), RAM_BASE, DEFAULT_RAM_SIZE)
    iss = on_iss(entry, segments)
    assert iss[1].reason == "exit" and iss[2]
    assert_same_run(on_verilator(entry, segments), iss, name)


@pytest.mark.parametrize("name", HALTS)
def test_each_halt_reason_equals_the_iss(name):
    body, halt, _ = HALTS[name]
    entry, segments = image(body + PRINT_AFTER + EXIT + ".data\ndata: .word 0, 0\n")
    iss = on_iss(entry, segments)
    assert_same_run(on_verilator(entry, segments), iss, name)
    # with 256 KiB of RAM "past-ram-end" (past the 16 KiB test RAM) is an ordinary load
    assert iss[1].reason == ("exit" if name == "past-ram-end" else Cause(halt.value).reason)


@pytest.mark.parametrize("name", ENGINE_CASES)
def test_sim_engine_equals_the_iss(name):
    # the pysim engine cases, through the same engine interface; on the default model
    # (the "nfu" case asks for LANES 2: the slow suite covers every LANES)
    source, options = ENGINE_CASES[name]
    options = {key: value for key, value in options.items() if key != "lanes"}
    entry_offset = options.pop("entry_offset", 0)
    limits = {"max_insns": 10**6, "max_cycles": None, **options}
    entry, segments = image(source)
    runs = {}
    for engine in ("iss", "verilator"):
        console, rows = bytearray(), []
        run = simulate(entry + entry_offset, segments, engine=engine, ram_size=DEFAULT_RAM_SIZE,
                       console=console.append, trace=rows, **limits)
        runs[engine] = (run.outcome, bytes(console), run.host_trace, [tuple(r) for r in rows])
    assert runs["verilator"] == runs["iss"]


@pytest.mark.parametrize("nfu", [False, True], ids=["rv32im", "nfu"])
def test_random_programs_equal_the_iss(nfu):
    for seed in range(25):
        seed += 7000 + 100 * nfu
        entry, segments = image(random_program(seed, 150, nfu))
        iss = on_iss(entry, segments)
        assert iss[1].reason == "exit" and len(iss[0]) >= 150, f"seed {seed}"
        assert_same_run(on_verilator(entry, segments), iss, f"seed {seed}")


PYSIM_PROGRAMS = {"loop-with-memory": PROGRAMS["loop-with-memory"], "nfu": NFU_PROGRAM,
                  "random-nfu": random_program(7300, 120, True)}


@pytest.mark.parametrize("name", PYSIM_PROGRAMS)
def test_verilator_equals_pysim(name):
    # pysim runs with the small test RAM (elaboration time); these programs stay in it
    source = PYSIM_PROGRAMS[name]
    result = run_asm(source, max_cycles=50_000, nfu=NFUConfig())
    rows = np.array([trace_row(r) for r in result.retired if not r.trap], dtype=TRACE_DTYPE)
    pysim = (rows, pysim_outcome(result), bytes(result.console), result.trace)
    entry, segments = image(source)
    assert_same_run(on_verilator(entry, segments), pysim, name)
    assert result.halt is not None and TEST_RAM < DEFAULT_RAM_SIZE


def test_text_trace_lines_are_the_spike_format_of_the_iss_rows():
    from spikekal.hw.verilator.model import run_program

    for seed in range(7400, 7405):
        entry, segments = image(random_program(seed, 300, True))
        rows, outcome, _, _ = on_iss(entry, segments)
        chunks: list[str] = []
        result = run_program(entry, segments, sink=lambda _records, text, c=chunks: c.append(text))
        assert result.outcome == outcome
        assert "".join(chunks) == "".join(format_row(tuple(r)) + "\n" for r in rows), seed
