"""C firmware: generated headers match their sources, the linker script matches the ISS
memory map, and GCC-built programs (crt0 + link.ld) print on the ISS exactly what an
independent Python computation of the same algorithm gives."""
import re
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

from spikekal.generators import c_headers
from spikekal.toolchain.asm import assemble
from spikekal.toolchain.disasm import source_text
from spikekal.toolchain.elf import read_elf
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from tests.support.bits import signed32
from tests.support.gnu import assert_matches_objdump

FIRMWARE = Path(c_headers.include_dir()).parent
CFLAGS = ["-march=rv32im", "-mabi=ilp32", "-O2", "-Wall", "-Wextra", "-Werror", "-nostdlib",
          "-ffreestanding"]


@pytest.mark.parametrize("name", sorted(c_headers.HEADERS))
def test_generated_headers_match_sources(name):
    text = (c_headers.include_dir() / name).read_text()
    assert text == c_headers.HEADERS[name](), (
        f"firmware/spikekal/firmware/include/{name} drifted; "
        "run python -m spikekal.generators.c_headers")


def test_generator_check_mode_reports_no_drift():
    assert c_headers.main(["--check"]) == 0


def test_link_script_matches_memory_map():
    text = (FIRMWARE / "link.ld").read_text()
    m = re.search(r"ORIGIN\s*=\s*(0x[0-9a-fA-F]+),\s*LENGTH\s*=\s*(\d+)K", text)
    assert m and int(m.group(1), 16) == RAM_BASE and int(m.group(2)) * 1024 == DEFAULT_RAM_SIZE


def build(gcc, tmp_path: Path, source: Path, stem: str) -> Path:
    elf = tmp_path / f"{stem}.elf"
    result = subprocess.run(gcc.command(source, elf, CFLAGS), capture_output=True, text=True)
    assert result.returncode == 0 and not result.stderr, result.stderr
    return elf


def simulate(elf: Path, *options: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spikekal", "sim", "--engine", "iss", *options,
                           str(elf)], capture_output=True, text=True, timeout=120)


def run_example(gcc, tmp_path, name) -> tuple[str, int]:
    elf = build(gcc, tmp_path, FIRMWARE / "examples" / f"{name}.c", name)
    result = simulate(elf)
    return result.stdout, result.returncode


def expected_sort() -> str:
    state, values = 12345, []
    for _ in range(64):
        state = (state * 1664525 + 1013904223) & 0xFFFFFFFF
        values.append(signed32(state) >> 8)
    values.sort()
    rows = [" ".join(str(v) for v in values[k:k + 8]) for k in range(0, 64, 8)]
    return "\n".join(rows) + f"\nsum {signed32(sum(values))}\n"


def expected_crc32() -> str:
    buffer = bytes((i * 7 + (i >> 3)) & 0xFF for i in range(1000))
    return (f'crc32("123456789") = {zlib.crc32(b"123456789"):08x}\n'
            f"crc32(buffer) = {zlib.crc32(buffer):08x}\n")


def expected_matrix() -> str:
    n, frac = 4, 16

    def qmul(a, b):  # round to nearest, ties up: floor((a*b + 2^15) / 2^16)
        return (a * b + (1 << (frac - 1))) >> frac

    a = [[(i - 2 * j) * 2**frac + i * j * 2**(frac - 3) for j in range(n)] for i in range(n)]
    b = [[3 * 2**(frac - 1) - (i + j) * 2**frac // 3 for j in range(n)] for i in range(n)]
    x = [(i + 1) * 2**frac // 7 for i in range(n)]
    c = [[sum(qmul(a[i][k], b[k][j]) for k in range(n)) for j in range(n)] for i in range(n)]
    y = [sum(qmul(c[i][k], x[k]) for k in range(n)) for i in range(n)]
    rows = [" ".join(map(str, row)) for row in c]
    trace = sum(c[i][i] for i in range(n))
    return "\n".join(rows) + "\ny " + " ".join(map(str, y)) + f"\ntrace {trace}\n"


@pytest.mark.parametrize("name, expected", [("sort", expected_sort), ("crc32", expected_crc32),
                                            ("matrix", expected_matrix)])
def test_example_prints_expected_output(gcc, tmp_path, name, expected):
    out, status = run_example(gcc, tmp_path, name)
    assert out == expected()
    assert status == 0


def test_crc32_check_value_is_the_published_one():
    assert expected_crc32().startswith('crc32("123456789") = cbf43926')


def test_nfu_macros_give_hand_worked_results(gcc, tmp_path):
    out, status = run_example(gcc, tmp_path, "nfu_demo")
    # LIF neuron 0 with K_V = 1, bias 60, V_TH 100: V = 60, 60 - 30 + 60 = 90,
    # 90 - 45 + 60 = 105 -> spike and reset; neuron 1 (bias 200) spikes every tick.
    assert out == ("cfgr V_TH = 100\nsaturated V = 8388607\ncleared V = 0\n"
                   "tick 1 mask = 2\nV0 after tick 1 = 60\ntick 2 mask = 2\n"
                   "V0 after tick 2 = 90\ntick 3 mask = 3\nV0 after spike = 0\n"
                   "count 0 = 1\ncount 1 = 3\nspike flag 0 = 1\nstatus = 0\n")
    assert status == 0


EXAMPLES = ("sort", "crc32", "matrix", "nfu_demo")


@pytest.mark.parametrize("name", EXAMPLES)
def test_gcc_output_disassembles_as_objdump_and_reassembles(binutils, gcc, tmp_path, name):
    """Real compiler output: our disassembly equals objdump's (both styles), and our
    assembler turns our --asm source back into the same sections."""
    elf = build(gcc, tmp_path, FIRMWARE / "examples" / f"{name}.c", name)
    original = [(s.name, s.addr, s.size, s.data) for s in read_elf(elf).sections]
    for aliases in (True, False):
        assert_matches_objdump(binutils, elf, aliases)
        again = assemble([(f"{name}.s", source_text(elf, aliases))])
        assert [(s.name, s.addr, s.size, s.data) for s in again.sections] == original


CRT0_PROBE = r"""
#include <stdint.h>
#include "spikekal_host.h"
static volatile uint32_t zeroed[300]; /* .bss: must read as zero */
static volatile uint32_t initialised = 0x1234; /* .data: must hold it */
int main(void)
{
    uint32_t marker;
    uintptr_t sp = (uintptr_t)&marker;
    for (int i = 0; i < 300; i++)
        if (zeroed[i] != 0)
            return 1;
    if (initialised != 0x1234)
        return 2;
    if (sp >= SK_RAM_BASE + SK_RAM_SIZE || sp < SK_RAM_BASE + SK_RAM_SIZE - 256)
        return 3;
    uint64_t c0 = sk_cycles(), i0 = sk_instret();
    sk_trace(0xabcd);
    if (sk_cycles() <= c0 || sk_instret() <= i0)
        return 4;
    sk_puts("ok\n");
    return 42;
}
"""


def test_crt0_clears_bss_sets_stack_and_exits_with_main_result(binutils, gcc, tmp_path):
    source = tmp_path / "probe.c"
    source.write_text(CRT0_PROBE)
    elf = build(gcc, tmp_path, source, "probe")
    # The ELF loader zeroes .bss itself; a raw image with 0xff over .bss shows crt0 clears it.
    raw = tmp_path / "probe.bin"
    image = binutils.binary(elf)
    bss = next(s for s in read_elf(elf).sections if s.name == ".bss")
    assert bss.addr - RAM_BASE >= len(image) and bss.size >= 1200
    raw.write_bytes(image + b"\xff" * (bss.addr + bss.size - RAM_BASE - len(image)))
    for program, options in ((elf, ()), (raw, ("--raw",))):
        result = simulate(program, *options)
        assert result.stdout == "ok\n", result.stderr
        assert result.returncode == 42, result.stderr
