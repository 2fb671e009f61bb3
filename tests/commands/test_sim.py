"""``spikekal sim``: console output, summary, exit statuses of every outcome, traces and
bad input, through the command-line entry point."""
import subprocess
import sys

import numpy as np
import pytest

from spikekal.toolchain.asm import assemble
from spikekal.commands.cli import main
from spikekal.toolchain.elf import write_elf
from spikekal.engines.iss.builder import Builder
from spikekal.machine.memory_map import HOST_BASE, RAM_BASE
from spikekal.machine.outcome import STATUS
from spikekal.machine.trace import read_trace
from tests.support.paths import PROGRAMS

HELLO = (PROGRAMS / "hello.s").read_text()


def sim(capfd, *argv):
    status = main(["sim", *map(str, argv)])
    out, err = capfd.readouterr()
    return status, out, err


def raw(tmp_path, builder, name="prog.bin"):
    path = tmp_path / name
    path.write_bytes(builder.image())
    return path


@pytest.fixture
def hello_elf(tmp_path):
    program = assemble([("hello.s", HELLO)])
    path = tmp_path / "hello.elf"
    write_elf(path, program.entry, program.sections, program.symbols)
    return path


def test_elf_program_prints_and_exits_with_its_code(capfd, hello_elf):
    status, out, err = sim(capfd, hello_elf)
    assert status == 42
    assert out == "hello, world\n"
    assert err.startswith("spikekal sim: exit code 42 (0x2a) after ")
    assert "instructions" in err and "cycles" in err and err.count("\n") == 1


def test_console_output_is_unbuffered(tmp_path):
    # The program prints, then spins until the limit: the text must already be out.
    b = Builder().li("x5", HOST_BASE).op("addi", "x6", imm=ord("!")).op("sb", rs1="x5", rs2="x6")
    b.label("spin").op("jal", "zero", target="spin")
    path = raw(tmp_path, b)
    proc = subprocess.run([sys.executable, "-m", "spikekal", "sim", "--raw", str(path),
                           "--max-insns", "50"],
                          capture_output=True, text=True, timeout=60)
    assert proc.stdout == "!" and proc.returncode == STATUS["limit"]


@pytest.mark.parametrize("build, reason, pc, count, words", [
    (lambda b: b.op("addi", "a7", imm=1).op("ecall"), "ecall", 4, 1, ["a7 = 1"]),
    (lambda b: b.op("ebreak"), "ebreak", 0, 0, ["breakpoint", "ebreak"]),
    (lambda b: b.op("addi", "x5", imm=1).word(0xFFFF_FFFF), "illegal", 4, 1,
     ["illegal instruction", "0xffffffff"]),
    (lambda b: b.op("jal", "ra", imm=6), "misaligned-fetch", 0, 0,
     ["instruction address misaligned", "address 0x80000006"]),
    (lambda b: b.op("lw", "x5", "zero", imm=2), "misaligned-access", 0, 0,
     ["load/store address misaligned", "address 0x00000002", "lw t0,2(zero)"]),
    (lambda b: b.op("addi", "x5", imm=-4).op("sw", rs1="x5", rs2="x5"), "bus-error", 4, 1,
     ["bus error", "address 0xfffffffc", "sw t0,0(t0)"]),
])
def test_halts_report_reason_pc_count_and_instruction(capfd, tmp_path, build, reason, pc, count,
                                                      words):
    status, _out, err = sim(capfd, "--raw", raw(tmp_path, build(Builder())))
    assert status == STATUS[reason]
    assert f"at pc 0x{RAM_BASE + pc:08x}" in err
    assert f"after {count} instructions" in err
    for word in words:
        assert word in err


def test_summary_gives_cycles_and_cpi_of_the_core_model(capfd, hello_elf):
    # 72 instructions: 13 taken j and the final taken beqz (+1 each), and each of the
    # 14 lbu feeding beqz stalls one cycle: 72 + 14 + 14 = 100 cycles
    _, _, err = sim(capfd, hello_elf)
    assert err.endswith("after 72 instructions, 100 cycles, CPI 1.39 [iss]\n")


def test_vcd_needs_an_rtl_engine(capfd, hello_elf, tmp_path):
    status, _, err = sim(capfd, hello_elf, "--vcd", tmp_path / "x.vcd")
    assert status == 2 and "--vcd needs an RTL engine (--engine pysim or verilator)" in err
    assert not (tmp_path / "x.vcd").exists()


def test_iss_engine_does_not_import_amaranth(hello_elf):
    code = ("import sys; from spikekal.commands.cli import main; "
            "status = main(['sim', sys.argv[1]]); "
            "print(status, any(m.split('.')[0] == 'amaranth' for m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code, str(hello_elf)], capture_output=True,
                          text=True, check=True)
    assert done.stdout.splitlines()[-1] == "42 False"


def test_limit_reports_and_has_its_own_status(capfd, tmp_path):
    b = Builder().label("spin").op("addi", "x5", "x5", imm=1).op("jal", "zero", target="spin")
    status, _, err = sim(capfd, "--raw", raw(tmp_path, b), "--max-insns", 1001)
    assert status == STATUS["limit"] == 124
    assert "run limit reached at pc 0x80000004" in err and "after 1001 instructions" in err
    assert "limit of 1001 instructions" in err


def test_cycle_limit_through_the_cli(capfd, tmp_path):
    b = Builder().label("spin").op("jal", "zero", target="spin")    # 2 cycles each
    status, _, err = sim(capfd, "--raw", raw(tmp_path, b), "--max-cycles", 101)
    assert status == STATUS["limit"]
    assert "limit of 101 cycles" in err and "after 51 instructions, 102 cycles" in err


def test_statuses_are_distinct_and_avoid_usage_error_and_signals():
    values = list(STATUS.values())
    assert len(set(values)) == len(values)
    assert all(2 < v < 126 for v in values)


def test_exit_code_is_reduced_to_8_bits(capfd, tmp_path):
    b = Builder().li("a0", 0x1_01).exit()
    status, _, err = sim(capfd, "--raw", raw(tmp_path, b))
    assert status == 1 and "exit code 257 (0x101)" in err


def test_trace_files_both_forms(capfd, tmp_path, hello_elf):
    trace = tmp_path / "run.trace"
    status, _, _ = sim(capfd, hello_elf, "--trace", trace)
    assert status == 42
    text, npz = read_trace(trace), read_trace(str(trace) + ".npz")
    assert len(text.records) == len(npz.records) > 50
    assert npz.outcome["reason"] == "exit" and npz.outcome["code"] == 42
    assert trace.read_text().splitlines()[0].startswith("core   0: 3 0x80000000 (0x")


def test_trace_format_npz_only(capfd, tmp_path, hello_elf):
    trace = tmp_path / "run.npz"
    sim(capfd, hello_elf, "--trace", trace, "--trace-format", "npz")
    assert np.load(trace)["records"].size > 50
    assert not (tmp_path / "run.npz.npz").exists()


def test_host_trace_file(capfd, tmp_path):
    b = (Builder().li("x5", HOST_BASE).li("x6", 0xABCD).op("sw", rs1="x5", rs2="x6", imm=8)
         .exit("zero"))
    out = tmp_path / "host.txt"
    status, _, _ = sim(capfd, "--raw", raw(tmp_path, b), "--host-trace", out)
    assert status == 0 and out.read_text() == "0x0000abcd\n"


def test_lanes_change_cycles_not_results(capfd, tmp_path):
    b = Builder().li("s1", 32).op("nfu.tick", "s2", "zero", "s1").exit("zero")
    path = raw(tmp_path, b)
    s1, _, err1 = sim(capfd, "--raw", path, "--lanes", 1)
    s8, _, err8 = sim(capfd, "--raw", path, "--lanes", 8)
    assert s1 == s8 == 0
    # 5 retired instructions of 1 cycle; nfu.tick of 32 neurons stalls for its latency
    # 6 + ceil(32 / LANES) (docs/core.md): 5 + 38 with LANES 1, 5 + 10 with LANES 8
    assert "after 5 instructions, 43 cycles" in err1
    assert "after 5 instructions, 15 cycles" in err8


@pytest.mark.parametrize("argv, message", [
    (["missing.elf"], "cannot read missing.elf: no such file"),
    (["/dev/null"], "empty file"),
    (["{bad}", "--ram-size", "lots"], "--ram-size 'lots'"),
    (["--raw", "{big}", "--ram-size", "1K"], "does not fit"),
    (["{big}"], "not an ELF file (no \\x7fELF magic); give --raw"),
    (["{x86}"], "RISC-V"),
    (["{bad}", "--max-insns", "-1"], "--max-insns -1"),
    (["{bad}", "--max-cycles", "-5"], "--max-cycles -5"),
    (["{bad}", "--trace", "/nonexistent/dir/t.log"], "--trace /nonexistent/dir/t.log: directory "
                                                     "/nonexistent/dir does not exist"),
    (["{bad}", "--host-trace", "/nonexistent/dir/h.txt"],
     "--host-trace /nonexistent/dir/h.txt: directory /nonexistent/dir does not exist"),
])
def test_bad_input_is_one_line_exit_2(capfd, tmp_path, argv, message):
    (tmp_path / "bad").write_bytes(b"\x13\x00\x00\x00")
    (tmp_path / "big").write_bytes(bytes(2048))
    elf = bytearray(52)
    elf[:7] = b"\x7fELF\x01\x01\x01"
    elf[16:20] = (2).to_bytes(2, "little") + (3).to_bytes(2, "little")  # ET_EXEC, EM_386
    (tmp_path / "x86").write_bytes(bytes(elf))
    argv = [a.format(bad=tmp_path / "bad", big=tmp_path / "big", x86=tmp_path / "x86")
            for a in argv]
    status, _out, err = sim(capfd, *argv)
    assert status == 2
    assert err.startswith("spikekal sim: error: ") and message in err and err.count("\n") == 1
    assert "Traceback" not in err
