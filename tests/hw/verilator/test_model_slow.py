"""The Verilator engine's long checks (``pytest -m slow``): thousands of random programs
and NFU-heavy programs at every LANES against the ISS, the long C examples, the SoC
without an NFU, and waveforms.

Per program the cost is kept small: one compiled model per configuration, the image
loaded at run time, both runs compared in-process as NumPy arrays. The RV32IM
programs are assembled by GNU ``as`` when it is installed (100 times faster than our
assembler on 2,000 lines; the binary is the same for both engines, and our assembler
is checked against GNU's in tests/toolchain), else by ours.
"""
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from spikekal.toolchain.elf import load_image
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.nfu.config import NFUConfig
from tests.support.core_asm import image
from tests.support.random_programs import Generator, random_program
from tests.support.verilator_runs import assert_same_run, iss_runs, on_iss, on_verilator

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("verilator")]
NFU_RAM = 64 * 1024     # the LANES models: a smaller RAM emits faster; programs fit


def rv32im_program(seed: int):
    """(entry, segments) of random program ``seed`` of 2,000 instructions, assembled by
    GNU as and ld when they are installed."""
    source = random_program(seed, 2000)
    gas, ld = shutil.which("riscv64-unknown-elf-as"), shutil.which("riscv64-unknown-elf-ld")
    if gas is None or ld is None:
        return image(source)
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "p.s").write_text(source)
        subprocess.run([gas, "-march=rv32im_zicsr", "-mabi=ilp32", "-o", "p.o", "p.s"],
                       cwd=folder, check=True)
        subprocess.run([ld, "-m", "elf32lriscv", "-N", "--no-warn-rwx-segments", "-e",
                        hex(RAM_BASE), f"-Ttext={RAM_BASE:#x}", "-o", "p.elf", "p.o"],
                       cwd=folder, check=True)
        return load_image(Path(folder) / "p.elf", RAM_BASE, DEFAULT_RAM_SIZE)


def test_2000_random_programs_of_2000_instructions_equal_the_iss():
    retired = 0
    with iss_runs(rv32im_program, range(10_000, 12_000)) as runs:
        for seed, entry, segments, iss in runs:
            assert iss[1].reason == "exit" and len(iss[0]) >= 1800, f"seed {seed}"
            assert_same_run(on_verilator(entry, segments), iss, f"seed {seed}")
            retired += len(iss[0])
    assert retired >= 4_000_000


class NfuHeavy(Generator):
    """The random generator with every other item an NFU operation, and one index in
    eight replaced by a random 32-bit value (out of range: the NFU's status flags)."""

    def simple(self):
        if self.rng.random() < 0.5:
            lines = self.nfu_op()
            if self.rng.random() < 0.125 and lines[0].startswith("li "):
                lines[0] = f"li {lines[0].split()[1]} {self.rng.randint(0, 2**32 - 1):#x}"
            return "\n".join(lines)
        return super().simple()


def nfu_program(seed: int):
    """(entry, segments) of NFU-heavy program ``seed`` of 2,000 items."""
    return image(NfuHeavy(seed, nfu=True).source(2000))


@pytest.mark.parametrize("lanes", [1, 2, 4, 8])
def test_100000_random_nfu_operations_equal_the_iss(lanes):
    nfu = NFUConfig(lanes=lanes)
    ram = DEFAULT_RAM_SIZE if lanes == 1 else NFU_RAM   # LANES 1: the default suite's model
    operations = 0
    first = 20_000 + 1000 * lanes
    with iss_runs(nfu_program, range(first, first + 1000), nfu, ram) as runs:
        for seed, entry, segments, iss in runs:
            assert iss[1].reason == "exit", f"seed {seed}"
            assert_same_run(on_verilator(entry, segments, nfu, ram_size=ram), iss,
                            f"seed {seed}")
            operations += int(iss[0]["nfu"].sum())
            if operations >= 100_000:
                break
    assert operations >= 100_000


@pytest.mark.parametrize("name", ["sort", "crc32"])
def test_long_c_example_equals_the_iss(gcc, tmp_path, name):
    entry, segments = load_image(gcc.example(tmp_path, name), RAM_BASE, DEFAULT_RAM_SIZE)
    iss = on_iss(entry, segments)
    assert iss[1].reason == "exit" and iss[2]
    assert_same_run(on_verilator(entry, segments), iss, name)


def test_soc_without_an_nfu_equals_the_iss_without_one():
    for seed in range(30):   # NFU rows are illegal instructions there, on both
        entry, segments = image(random_program(13_000 + seed, 300, nfu=seed % 3 == 0))
        iss = on_iss(entry, segments, None, ram_size=NFU_RAM)
        assert_same_run(on_verilator(entry, segments, None, ram_size=NFU_RAM), iss,
                        f"seed {13_000 + seed}")
        if seed % 3 == 0:
            assert iss[1].reason == "illegal" and iss[1].detail == "no NFU attached to this machine"


WAVE_RAM = 16 * 1024


def test_vcd_waveform_holds_the_clock_and_the_retirement_port(tmp_path, capfd):
    from spikekal.commands.cli import main

    program = tmp_path / "p.bin"
    _entry, segments = image("li a0, 5\nadd a1, a0, a0\nli t0, 0x10000004\nsw a1, 0(t0)\n")
    program.write_bytes(segments[0][1])
    vcd = tmp_path / "run.vcd"
    status = main(["sim", "--raw", str(program), "--engine", "verilator", "--vcd", str(vcd),
                   "--ram-size", str(WAVE_RAM)])
    assert status == 10, capfd.readouterr().err
    header, _, changes = vcd.read_text().partition("$enddefinitions $end")
    assert "$timescale" in header and " clk " in header and " retire " in header
    clock = header.split(" clk ")[0].split()[-1]
    # one rising edge per cycle: 2 of fill, 5 instructions, the exit store's retirement
    assert changes.count(f"\n1{clock}\n") >= 2 + 5 + 1


def test_fst_waveform_is_written(tmp_path):
    from spikekal.hw.verilator.model import run_program

    entry, segments = image("li a0, 5\nli t0, 0x10000004\nsw a0, 0(t0)\n")
    fst = tmp_path / "run.fst"
    result = run_program(entry, segments, ram_size=WAVE_RAM, nfu=None, waveform=str(fst))
    assert result.outcome.code == 5
    assert fst.stat().st_size > 100 and fst.read_bytes()[0] == 0   # FST header block
