"""The SoC under pysim: halts, host device, image loading, and the ISS commit trace.

Each halt reason is provoked by a short program and checked for reason, pc and
value, and for precision (nothing after the halting instruction has an effect).
The equivalence tests run the same program on the ISS (``spikekal.engines.iss`` with its
default timing model, which is the core's cycle model, docs/core.md) and compare
every commit row, ``cycle`` included.
"""
import pytest

from spikekal.errors import UserError
from spikekal.hw.core.divider import EXTRA_CYCLES as DIVIDE_EXTRA
from spikekal.hw.core.multiplier import EXTRA_CYCLES as MULTIPLY_EXTRA
from spikekal.hw.core.layouts import Halt
from spikekal.hw.core.retirement import trace_row
from spikekal.hw.pysim_engine import run
from spikekal.hw.soc import SoC, check_entry, ram_words
from spikekal.machine.memory_map import RAM_BASE
from spikekal.engines.iss import DEFAULT_TIMING, TimingModel
from spikekal.machine.outcome import Cause
from spikekal.nfu.config import NFUConfig
from spikekal.engines.simulate import simulate
from tests.support.core_asm import EXIT, TEST_RAM, image, run_asm
from tests.support.random_programs import random_program
from tests.support.soc_cases import (
    ENGINE_CASES,
    HALTS,
    NFU_PROGRAM,
    PRINT_AFTER,
    PROGRAMS,
    iss_trace,
)


def test_console_and_trace_stream():
    result = run_asm("""
        li t0, 0x10000000
        li t1, 'H'
        sb t1, 0(t0)
        li t1, 'i'
        sw t1, 0(t0)
        li t1, 0xdeadbeef
        sw t1, 8(t0)
        li t1, 3
        sw t1, 4(t0)
    """ + PRINT_AFTER)
    assert bytes(result.console) == b"Hi"
    assert result.trace == [0xDEADBEEF]
    assert result.halt.halt == Halt.EXIT and result.halt.halt_value == 3
    assert not result.halt.trap          # the exit store retires


def test_the_fpga_build_has_no_engine_ports_and_runs_from_its_entry():
    """``engine=False`` (what ``spikekal synth soc`` builds): the console and trace pins
    alone, and the program still runs from ``entry`` and prints."""
    from amaranth.sim import Simulator

    entry, segments = image("""
        li t0, 0x10000000
        li t1, 'H'
        sb t1, 0(t0)
        li t1, 'i'
        sw t1, 0(t0)
    1:  j 1b
    """)
    soc = SoC(entry, segments, ram_size=TEST_RAM, engine=False)
    assert set(soc.signature.members) == {"console_valid", "console_data", "trace_valid",
                                          "trace_data"}
    printed = []

    async def bench(ctx):
        for _ in range(200):
            await ctx.tick()
            if ctx.get(soc.console_valid):
                printed.append(ctx.get(soc.console_data))

    sim = Simulator(soc)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    assert bytes(printed) == b"Hi"


@pytest.mark.parametrize("name", HALTS)
def test_each_halt_reason_is_precise(name):
    body, reason, value = HALTS[name]
    source = body + PRINT_AFTER + EXIT + ".data\ndata: .word 0, 0\n"
    result = run_asm(source)
    halt = result.halt
    _entry, _ = image(source)
    labels = {"data": RAM_BASE + _text_size(source), "halt": halt.pc}
    if isinstance(value, str):
        base, offset = value.split("+")
        value = labels[base] + int(offset)
    assert (halt.halt, halt.halt_value, halt.trap) == (reason, value, 1)
    assert result.console == bytearray()               # nothing after it ran
    assert result.retired[-1] is halt and halt.rd_addr == 0 and not halt.mem_wmask


def _text_size(source: str) -> int:
    """Size of the text section (data follows it directly)."""
    _entry, segments = image(source)
    return segments[1][0] - RAM_BASE


def test_fetch_outside_ram_is_a_bus_error_at_the_target():
    result = run_asm("li t0, 0x4000\njr t0" + EXIT)
    assert (result.halt.halt, result.halt.pc, result.halt.halt_value) == \
        (Halt.BUS_ERROR_FETCH, 0x4000, 0x4000)


def test_running_off_the_end_of_ram_is_a_bus_error_at_its_end():
    """The sequential fetch after the RAM's last word, a taken branch below its first:
    each decided from its own candidate's check (``Execute.next_fault``)."""
    result = run_asm(f"j last\n.space {TEST_RAM - 8}\nlast: addi a0, a0, 1\n")
    assert (result.halt.halt, result.halt.pc, result.halt.halt_value) == \
        (Halt.BUS_ERROR_FETCH, RAM_BASE + TEST_RAM, RAM_BASE + TEST_RAM)
    assert result.retired[-2].pc == RAM_BASE + TEST_RAM - 4
    result = run_asm("nop\nbeq zero, zero, . - 8" + EXIT)
    assert (result.halt.halt, result.halt.pc, result.halt.halt_value) == \
        (Halt.BUS_ERROR_FETCH, RAM_BASE - 4, RAM_BASE - 4)


def test_vcd_waveform_holds_the_retirement_port(tmp_path):
    path = tmp_path / "run.vcd"
    result = run_asm("li a0, 5\nadd a1, a0, a0" + EXIT, vcd=str(path))
    text = path.read_text()
    assert result.halt.halt == Halt.EXIT
    assert text.startswith("$comment") and "retire.pc" in text and "$enddefinitions" in text


def test_cycle_limit_ends_a_run_that_does_not_halt():
    result = run_asm("1: j 1b", max_cycles=200)
    assert result.halt is None and result.cycles == 200


def test_image_that_does_not_fit_is_refused():
    with pytest.raises(UserError, match="does not fit"):
        ram_words([(RAM_BASE + TEST_RAM - 4, b"\0" * 8)], TEST_RAM)
    with pytest.raises(UserError, match="entry point"):
        check_entry(0x1000, TEST_RAM)
    assert ram_words([(RAM_BASE + 4, b"\x01\x02\x03\x04\x05")], 12) == [0, 0x04030201, 5]
    assert ram_words([(RAM_BASE + 4, b"\x01\x00\x00\x00")], 16) == [0, 1]   # then the RAM's zeros


def test_default_ram_holds_256_kib():
    result = run(SoC(RAM_BASE, image(f"""
        li t0, {RAM_BASE + 256 * 1024 - 4:#x}
        li t1, 0x5a5a
        sw t1, 0(t0)
        lw a0, 0(t0)
    """ + EXIT)[1]), 200)
    assert result.halt.halt == Halt.EXIT
    load = next(r for r in result.retired if r.mem_rmask)
    assert (load.mem_addr, load.rd_wdata) == (RAM_BASE + 256 * 1024 - 4, 0x5A5A)


# ---- equivalence with the ISS ---------------------------------------------------------

@pytest.mark.parametrize("name", [*PROGRAMS, "nfu-lanes-1", "nfu-lanes-4"])
def test_commit_trace_equals_the_iss(name):
    nfu = NFUConfig(lanes=int(name[-1])) if name.startswith("nfu") else None
    source = NFU_PROGRAM if nfu else PROGRAMS[name]
    rows, outcome, _ = iss_trace(source, nfu)
    result = run_asm(source, max_cycles=20000, nfu=nfu)
    rtl_rows = [trace_row(r) for r in result.retired if not r.trap]
    for index, (iss_row, rtl_row) in enumerate(zip(rows, rtl_rows, strict=False)):
        assert rtl_row == tuple(iss_row), f"first divergence at instruction {index}"
    assert len(rtl_rows) == len(rows)
    halt = result.halt
    assert Cause(halt.halt.value).reason == outcome.reason
    assert halt.pc == outcome.pc and result.instret == outcome.instret
    if outcome.reason == "exit":
        assert halt.halt_value == outcome.code


# ---- the sim engine entry point against the ISS engine ------------------------------

@pytest.mark.parametrize("name", ENGINE_CASES)
def test_sim_engine_outcome_console_and_trace_equal_the_iss(name):
    source, options = ENGINE_CASES[name]
    options = dict(options)
    entry = image(source)[0] + options.pop("entry_offset", 0)
    segments = image(source)[1]
    lanes = options.pop("lanes", None)
    limits = {"max_insns": 10**6, "max_cycles": None, **options}
    nfu = NFUConfig() if lanes is None else NFUConfig(lanes=lanes)
    runs = {}
    for engine in ("iss", "pysim"):
        console, rows = bytearray(), []
        run = simulate(entry, segments, engine=engine, ram_size=TEST_RAM, nfu=nfu,
                       console=console.append, trace=rows, **limits)
        runs[engine] = (run.outcome, bytes(console), run.host_trace, [tuple(r) for r in rows])
    for got, want in zip(runs["pysim"], runs["iss"], strict=True):
        assert got == want
    # without a commit trace the engine sleeps through quiet cycles: the same outcome
    console = bytearray()
    run = simulate(entry, segments, engine="pysim", ram_size=TEST_RAM, nfu=nfu,
                   console=console.append, **limits)
    assert (run.outcome, bytes(console), run.host_trace) == runs["iss"][:3]


# ---- random programs ------------------------------------------------------------------

def check_random_program(seed: int, length: int, nfu: NFUConfig | None = None):
    source = random_program(seed, length, nfu is not None)
    console = bytearray()
    rows, outcome, host_trace = iss_trace(source, nfu, console.append)
    result = run_asm(source, max_cycles=400_000, nfu=nfu)
    assert (result.console, result.trace) == (console, host_trace), f"seed {seed}"
    rtl_rows = [trace_row(r) for r in result.retired if not r.trap]
    for index, (iss_row, rtl_row) in enumerate(zip(rows, rtl_rows, strict=False)):
        assert rtl_row == tuple(iss_row), (
            f"seed {seed}: first divergence at instruction {index}, pc {iss_row[0]:#x}")
    assert len(rtl_rows) == len(rows), f"seed {seed}"
    assert outcome.reason == "exit" and result.halt.halt_value == outcome.code, f"seed {seed}"
    return len(rows)


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow),
                                  pytest.param(2, marks=pytest.mark.slow)])
def test_random_programs_match_the_iss(seed):
    assert check_random_program(seed, 150) >= 150


@pytest.mark.parametrize("lanes", [1, 8])
def test_random_nfu_programs_match_the_iss(lanes):
    assert check_random_program(50 + lanes, 150, NFUConfig(lanes=lanes)) >= 150


@pytest.mark.slow
def test_many_random_programs_match_the_iss():
    for seed in range(1000, 1200):   # 560 static instructions: skipped ones retire not
        assert check_random_program(seed, 560) >= 500, f"seed {seed}"


@pytest.mark.slow
def test_many_random_nfu_programs_match_the_iss():
    for seed in range(2000, 2040):
        assert check_random_program(seed, 560, NFUConfig(lanes=1 << seed % 4)) >= 500, \
            f"seed {seed}"


@pytest.mark.parametrize("register", ["a0", "a7"])
def test_load_into_an_ecall_register_costs_the_same_on_both(register):
    from spikekal.hw.pysim_engine import outcome

    # la (2) + li (1) + lw (1) + its load-use stall, since ecall reads a0 and a7 (1)
    setup = "li a7, 93\nlw a0, 0(t0)" if register == "a0" else "li a0, 3\nlw a7, 0(t0)"
    source = f"la t0, data\n{setup}\necall\n.data\ndata: .word 93\n"
    _, iss_outcome, _ = iss_trace(source)
    assert iss_outcome.reason == "exit" and iss_outcome.cycles == 5
    assert outcome(run_asm(source)) == iss_outcome


def test_iss_default_timing_is_the_core_cycle_model():
    assert DEFAULT_TIMING == TimingModel(branch_taken=1, jal=1, jalr=1, load_use=1,
                                         mul=MULTIPLY_EXTRA, div=DIVIDE_EXTRA, nfu_issue=1)
