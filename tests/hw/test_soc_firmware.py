"""GCC-built C firmware (firmware/spikekal/firmware/examples, crt0 + link.ld) on the SoC:
the commit trace, console output and outcome equal the ISS's (with its default timing
model)."""
import pytest

from spikekal.toolchain.elf import load_image
from spikekal.hw.core.retirement import trace_row
from spikekal.hw.pysim_engine import outcome, run
from spikekal.hw.soc import SoC
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.engines.iss import Machine, run as iss_run
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel


def check_example(gcc, tmp_path, name: str):
    entry, segments = load_image(gcc.example(tmp_path, name), RAM_BASE, DEFAULT_RAM_SIZE)
    console, rows = bytearray(), list[tuple]()
    machine = Machine(DEFAULT_RAM_SIZE, nfu=NFUModel(NFUConfig()), console=console.append)
    machine.load(entry, segments)
    iss_outcome = iss_run(machine, trace=rows)
    result = run(SoC(entry, segments, nfu=NFUConfig()), 2_000_000)
    rtl_rows = [trace_row(r) for r in result.retired if not r.trap]
    for index, (iss_row, rtl_row) in enumerate(zip(rows, rtl_rows, strict=False)):
        assert rtl_row == tuple(iss_row), f"{name}: first divergence at instruction {index}"
    assert len(rtl_rows) == len(rows)
    assert result.console == console and console
    assert outcome(result) == iss_outcome
    return iss_outcome


@pytest.mark.parametrize("name", ["matrix", "nfu_demo"])
def test_c_example_matches_the_iss(gcc, tmp_path, name):
    assert check_example(gcc, tmp_path, name).reason == "exit"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sort", "crc32"])
def test_long_c_example_matches_the_iss(gcc, tmp_path, name):
    assert check_example(gcc, tmp_path, name).reason == "exit"
