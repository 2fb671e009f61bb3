"""``spikekal sim --engine pysim`` through the command line: the same stdout, summary,
exit status and commit trace as ``--engine iss`` for a program that exits and for
every failure outcome; ``--vcd`` writes a waveform of the run."""
import re

import pytest

from spikekal.toolchain.asm import assemble
from spikekal.commands.cli import main
from spikekal.toolchain.elf import write_elf
from spikekal.hw.core.layouts import PIPELINE_FILL
from spikekal.machine.outcome import STATUS
from spikekal.machine.trace import read_trace
from tests.support.core_asm import EXIT
from tests.support.paths import PROGRAMS

HELLO = (PROGRAMS / "hello.s").read_text()
PRINT_OK = "li t1, 0x10000000\nli t2, 'o'\nsb t2, 0(t1)\nli t2, 'k'\nsb t2, 0(t1)\n"


def elf(tmp_path, source: str, name: str = "prog.elf") -> str:
    program = assemble([("prog.s", source)])
    path = tmp_path / name
    write_elf(path, program.entry, program.sections, program.symbols)
    return str(path)


def sim(capfd, *argv):
    """(status, stdout, stderr) of ``spikekal sim ARGV``."""
    status = main(["sim", *map(str, argv)])
    out, err = capfd.readouterr()
    return status, out, err


def both_engines(capfd, tmp_path, program, *options):
    """Run ``program`` on both engines with npz traces; assert the same stdout, stderr
    (but for the engine's name), status and trace (``spikekal compare`` exit 0)."""
    runs = {}
    for engine in ("iss", "pysim"):
        trace = tmp_path / f"{engine}.npz"
        runs[engine] = sim(capfd, program, "--engine", engine, "--trace", trace,
                           "--trace-format", "npz", *options)
    (status, out, err), (p_status, p_out, p_err) = runs["iss"], runs["pysim"]
    assert (p_status, p_out) == (status, out)
    assert err.endswith(" [iss]\n") and p_err == err.replace(" [iss]\n", " [pysim]\n")
    assert main(["compare", str(tmp_path / "iss.npz"), str(tmp_path / "pysim.npz")]) == 0
    assert capfd.readouterr().out.startswith("traces agree: ")
    return status, out, err


def test_assembled_program_same_output_summary_status_and_trace(capfd, tmp_path):
    status, out, err = both_engines(capfd, tmp_path, elf(tmp_path, HELLO))
    # 72 instructions: la (2) and li (1), 5 per byte for 13 bytes, the last lbu and
    # beqz, li a0 and li a7: 3 + 65 + 2 + 2
    assert (status, out) == (42, "hello, world\n")
    assert "exit code 42 (0x2a) after 72 instructions, " in err and ", CPI " in err


def test_c_firmware_example_same_on_both_engines(capfd, gcc, tmp_path):
    status, out, _ = both_engines(capfd, tmp_path, gcc.example(tmp_path, "nfu_demo"))
    assert status == 0 and out


# name: (instructions up to the trap, reason, text of the summary, instructions retired:
# PRINT_OK's 5 and those of the body before the trap)
FAILURES = {
    "illegal": (".word 0xffffffff", "illegal", "illegal instruction at pc", 5),
    "misaligned-access": ("la t0, data\nlw a0, 2(t0)", "misaligned-access",
                          "load/store address misaligned at pc", 7),
    "bus-error": ("li t0, 0x20000000\nsw a0, 0(t0)", "bus-error", "address 0x20000000", 6),
    "ebreak": ("ebreak", "ebreak", "breakpoint (ebreak) at pc", 5),
}


@pytest.mark.parametrize("name", FAILURES)
def test_each_trap_gives_the_same_outcome_on_both_engines(capfd, tmp_path, name):
    body, reason, message, retired = FAILURES[name]
    source = PRINT_OK + body + "\n" + PRINT_OK + EXIT + ".data\ndata: .word 0, 0\n"
    status, out, err = both_engines(capfd, tmp_path, elf(tmp_path, source))
    assert (status, out) == (STATUS[reason], "ok")       # nothing after the trap ran
    assert message in err and f"after {retired} instructions" in err


def test_cycle_limit_same_on_both_engines(capfd, tmp_path):
    source = PRINT_OK + "1: addi a0, a0, 1\nj 1b\n"
    status, out, err = both_engines(capfd, tmp_path, elf(tmp_path, source), "--max-cycles", 100)
    # 5 instructions of 1 cycle, then addi (1) + j (2): addi number k starts at 5 + 3k,
    # j at 6 + 3k; j 31 starts at 99 and runs into cycle 100, so the run stops before
    # addi 32 at 101, after 5 + 2 * 32 = 69 instructions
    assert (status, out) == (STATUS["limit"], "ok")
    assert "limit of 100 cycles, after 69 instructions, 101 cycles" in err


def test_image_too_large_for_the_ram_same_on_both_engines(capfd, tmp_path):
    program = tmp_path / "big.bin"
    program.write_bytes(bytes(8192))
    results = [sim(capfd, "--raw", program, "--engine", engine, "--ram-size", "4K")
               for engine in ("iss", "pysim")]
    assert results[0] == results[1]
    status, out, err = results[0]
    assert status == 2 and out == "" and "does not fit" in err


def test_vcd_is_a_waveform_of_the_run(capfd, tmp_path):
    program, vcd = elf(tmp_path, HELLO), tmp_path / "run.vcd"
    trace = tmp_path / "run.npz"
    status, _, _ = sim(capfd, program, "--engine", "pysim", "--vcd", vcd, "--ram-size", "1K",
                       "--trace", trace, "--trace-format", "npz")
    assert status == 42
    header, _, changes = vcd.read_text().partition("$enddefinitions $end")
    assert header.startswith("$comment") and "$date" in header and "$timescale" in header
    clock = re.search(r"\$var wire 1 (\S+) clk \$end", header).group(1)
    pc_var = re.search(r"\$var wire 32 (\S+) \\retire\.pc \$end", header).group(1)
    run = read_trace(trace)
    # one rising clock edge per simulated cycle: the fill, the counted cycles, retirement
    assert changes.count(f"\n1{clock}\n") >= PIPELINE_FILL + run.outcome["cycles"] + 1
    seen = {int(v, 2) for v in re.findall(rf"^b([01]+) {re.escape(pc_var)}$", changes, re.M)}
    assert set(run.records["pc"].tolist()) <= seen


def test_unwritable_vcd_is_a_user_error(capfd, tmp_path):
    status, _, err = sim(capfd, elf(tmp_path, HELLO), "--engine", "pysim",
                         "--vcd", tmp_path / "missing" / "x.vcd")
    assert status == 2 and err == (f"spikekal sim: error: --vcd {tmp_path}/missing/x.vcd: "
                                   f"directory {tmp_path}/missing does not exist\n")


def test_pysim_has_a_default_cycle_limit_and_says_so(capfd, tmp_path, monkeypatch):
    monkeypatch.setattr("spikekal.hw.pysim_engine.DEFAULT_MAX_CYCLES", 300)
    status, _, err = sim(capfd, elf(tmp_path, "1: j 1b\n"), "--engine", "pysim")
    assert status == STATUS["limit"] and "limit of 300 cycles, after 150 instructions" in err
    assert err.endswith("[pysim] (the default limit; --max-insns or --max-cycles sets another)\n")


def test_pysim_refuses_a_ram_past_its_limit_before_building_the_soc(tmp_path, capfd,
                                                                     monkeypatch):
    import spikekal.hw.pysim_engine

    monkeypatch.setattr(spikekal.hw.pysim_engine, "SoC", lambda *a, **k: pytest.fail("built"))
    status, out, err = sim(capfd, elf(tmp_path, EXIT), "--engine", "pysim", "--ram-size", "2G")
    assert (status, out) == (2, "") and err == (
        "spikekal sim: error: a RAM of 2147483648 bytes: the pysim engine takes at most 256M "
        "(268435456 bytes; Amaranth's simulator holds every word, 4 bytes of memory per byte "
        "of RAM); use the iss engine for a larger RAM\n")


def test_a_large_ram_costs_no_per_word_initial_value():
    """The SoC's RAM image stops at the last word a segment reaches: the rest is the
    memory's own zero (a 256M RAM took minutes of Amaranth's per-word set-up before)."""
    from spikekal.hw.soc import RAM_BASE, ram_words

    assert ram_words([(RAM_BASE + 8, b"\x01")], 256 << 20) == [0, 0, 1]
    assert ram_words([(RAM_BASE, bytes(64))], 1 << 31) == []
