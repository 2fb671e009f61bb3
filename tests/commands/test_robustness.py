"""Hostile input in every command: each example of docs/robustness.md, as the tools handle it.

One test per row of docs/robustness.md (the table names these tests; a test below
checks that it still does). Each asserts the documented outcome: one line in the
documented format, the exit status, and that no input or earlier output was touched.
Ctrl-C and a full standard output go through real processes in test_cli.py.
"""
import csv
import os
import re
import struct

import numpy as np
import pytest

from spikekal.toolchain.asm import AsmError, assemble
from spikekal.commands.cli import main
from spikekal.toolchain.elf import write_elf
from spikekal.machine.trace import TraceWriter
from tests.support.paths import DOCS, TESTS

ROBUSTNESS = DOCS / "robustness.md"
LOOP = "loop: j loop\n"


def run(capfd, *argv):
    """(status, stdout, stderr) of the command in-process."""
    status = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return status, out, err


def one_error(status, err, prog, expected):
    assert (status, err) == (2, f"spikekal {prog}: error: {expected}\n")


def asm_lines(tmp_path, capfd, text, *options):
    src = tmp_path / "t.s"
    src.write_bytes(text if isinstance(text, bytes) else text.encode())
    status, _, err = run(capfd, "asm", src, "-o", tmp_path / "t.elf", *options)
    return status, err.replace(f"{src}", "t.s").splitlines()


@pytest.fixture
def loop_elf(tmp_path):
    program = assemble([("loop.s", LOOP)])
    path = tmp_path / "loop.elf"
    write_elf(path, program.entry, program.sections, program.symbols)
    return path


def trace_csv(path, values, header="t,x"):
    path.write_text(header + "\n" + "".join(f"{0.1 * i:.1f},{float(v)!r}\n"
                                            for i, v in enumerate(values)))
    return path


def noisy(n=200, scale=1.0, seed=0):
    rng = np.random.default_rng(seed)
    return scale * (0.1 * np.arange(n) + rng.standard_normal(n))


def test_the_robustness_table_names_only_tests_that_exist():
    names = set(re.findall(r"`(test_[a-z0-9_]+)`", ROBUSTNESS.read_text()))
    assert names and names <= _test_names()


def _test_names() -> set[str]:
    """Every test function defined anywhere under tests/."""
    found = set()
    for path in TESTS.rglob("test_*.py"):
        found |= set(re.findall(r"^def (test_\w+)", path.read_text(), re.M))
    return found


# ---- resource exhaustion ---------------------------------------------------------------

def test_rept_around_space_stops_when_the_ram_is_full(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, ".rept 65536\n.rept 65536\n.space 16777216\n"
                                               ".endr\n.endr\n")
    assert (status, lines) == (1, [
        "t.s:3:1: error: section .text takes the program to 16777216 bytes, past the 262144 "
        "bytes from 0x80000000 to the end of the 262144-byte RAM; assembly stopped"])


def test_nested_rept_is_bounded_by_work(tmp_path, capfd, monkeypatch):
    monkeypatch.setattr("spikekal.toolchain.asm.limits.MAX_EXPANDED_TOKENS", 1000)
    status, lines = asm_lines(tmp_path, capfd, ".rept 5000\n.rept 5000\n.set x, 1\n.endr\n.endr\n")
    assert (status, lines) == (1, ["t.s:3:1: error: .rept, .irp and macro expansion reached 1000 "
                                   "tokens; assembly stopped"])


@pytest.mark.slow
def test_nested_rept_stops_at_the_real_limit(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, ".rept 5000\n.rept 5000\n.set x, 1\n.endr\n.endr\n")
    assert (status, lines) == (1, ["t.s:3:1: error: .rept, .irp and macro expansion reached "
                                   "1048576 tokens; assembly stopped"])


def test_macro_doubling_its_argument_is_bounded_by_text(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, ".macro M a\nM \\a\\a\n.endm\nM x\n")
    assert (status, lines) == (1, ["t.s:2:1: error: macro and .irp expansion produced more "
                                   "than 4194304 characters; assembly stopped (in macro M used "
                                   "at t.s:2, 19 levels) (in macro M used at t.s:4)"])


@pytest.mark.parametrize("expression, value", [
    ("+".join(["1"] * 1000), 1000),
    ("(" * 200 + "7" + ")" * 200, 7),
    ("-" * 2001 + "7", -7),
    # GNU as (2.40) crashes on the first: it parses parentheses by recursion
    pytest.param("(" * 100_000 + "7" + ")" * 100_000, 7, marks=pytest.mark.slow),
    pytest.param("-".join(["1"] * 100_000), 1 - 99_999, marks=pytest.mark.slow),
])
def test_long_and_deep_expressions_assemble(expression, value):
    program = assemble([("t.s", f".dword {expression}\n")])
    assert int.from_bytes(program.image()[1], "little", signed=True) == value


def test_a_chain_of_later_defined_symbols_has_a_stated_limit():
    chain = "".join(f".equ s{i}, s{i - 1} + 1\n" for i in range(150, 0, -1))
    with pytest.raises(AsmError) as info:
        assemble([("t.s", ".word s150\n" + chain + ".data\ns0:\n")])
    assert next(d.message for d in info.value.diagnostics if d.severity == "error").endswith(
        "is defined through more than 100 symbols that are set later in the file; set them "
        "before they are used")
    ok = "".join(f".equ s{i}, s{i - 1} + 1\n" for i in range(90, 0, -1))
    assemble([("t.s", ".word s90\n" + ok + ".data\ns0:\n")])


def test_filter_states_its_column_limit_before_any_work(tmp_path, capfd):
    header = "t," + ",".join(f"c{i}" for i in range(5000))
    path = tmp_path / "wide.csv"
    path.write_text(header + "\n" + "".join(f"{i},{','.join(['1.5'] * 5000)}\n"
                                            for i in range(3)))
    status, _, err = run(capfd, "filter", path)
    one_error(status, err, "filter", f"{path}: 5000 observation columns; model cv takes at "
                                     "most 8 (Spike-Kal's network has at most 16 states, two "
                                     "per column)")


def test_the_column_limit_is_the_networks_state_limit():
    from spikekal.models.config import NetworkConfig
    from spikekal.errors import UserError
    from spikekal.models.observations import MAX_CV_COLUMNS

    def config(columns):
        n, m = 2 * columns, columns
        return NetworkConfig(n_state=n, n_obs=m)
    config(MAX_CV_COLUMNS)
    with pytest.raises(UserError, match="n_state"):
        config(MAX_CV_COLUMNS + 1)


# ---- outputs that destroy inputs --------------------------------------------------------

def test_filter_out_is_not_the_input(tmp_path, capfd):
    path = trace_csv(tmp_path / "keep.csv", noisy())
    before = path.read_bytes()
    status, out, err = run(capfd, "filter", path, "--out", path)
    one_error(status, err, "filter", f"--out {path}: is the same file as the input {path}; "
                                     "refusing to overwrite it")
    assert out == "" and path.read_bytes() == before


@pytest.mark.parametrize("flag", ["--trace", "--vcd", "--host-trace"])
def test_sim_outputs_are_not_the_program(tmp_path, capfd, loop_elf, flag):
    before = loop_elf.read_bytes()
    engine = ["--engine", "pysim"] if flag == "--vcd" else []
    status, _, err = run(capfd, "sim", loop_elf, *engine, flag, loop_elf)
    one_error(status, err, "sim", f"{flag} {loop_elf}: is the same file as the input {loop_elf};"
                                  " refusing to overwrite it")
    assert loop_elf.read_bytes() == before


def test_asm_output_through_a_hard_link_to_the_source(tmp_path, capfd):
    src, link = tmp_path / "src.s", tmp_path / "link.s"
    src.write_text(LOOP)
    os.link(src, link)
    status, _, err = run(capfd, "asm", src, "-o", link)
    one_error(status, err, "asm", f"-o {link}: is the same file as the input {src}; refusing "
                                  "to overwrite it")
    assert src.read_text() == LOOP


def test_asm_checks_every_output_before_writing_any(tmp_path, capfd):
    src, good = tmp_path / "other.s", tmp_path / "good.elf"
    src.write_text("nop\n")
    good.write_bytes(b"the earlier program")
    status, _, err = run(capfd, "asm", src, "-o", good, "--bin", tmp_path / "nodir" / "x.bin")
    one_error(status, err, "asm", f"--bin {tmp_path}/nodir/x.bin: directory {tmp_path}/nodir "
                                  "does not exist")
    assert good.read_bytes() == b"the earlier program"
    assert sorted(os.listdir(tmp_path)) == ["good.elf", "other.s"]


def test_reproduce_checks_its_folder_before_computing(capfd):
    status, out, err = run(capfd, "reproduce", "linear", "--seeds", "1", "--out", "/proc/self")
    assert status == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("spikekal reproduce: error: --out /proc/self: cannot write in this "
                          "directory: ")


# ---- silently wrong results --------------------------------------------------------------

@pytest.mark.parametrize("line, col", [("li a0, 0x10000000000000002a", 8),
                                       (".word 0x10000000000000002a", 7),
                                       ("li a0, 18446744073709551658", 8)])
def test_literals_wider_than_64_bits_are_errors(tmp_path, capfd, line, col):
    status, lines = asm_lines(tmp_path, capfd, line + "\n")
    assert status == 1 and len(lines) == 1
    assert re.fullmatch(rf"t.s:1:{col}: error: constant \S+ does not fit in 64 bits", lines[0])
    assert not (tmp_path / "t.elf").exists()


def test_ram_size_has_the_same_units_and_range_in_asm_and_sim(tmp_path, capfd, loop_elf):
    for size in ("4G", "4194304K", "0x100000000", "6", "0"):
        status, lines = asm_lines(tmp_path, capfd, LOOP, "--ram-size", size)
        assert status == 2 and lines == [f"spikekal asm: error: --ram-size {size}: must be a "
                                         "positive multiple of 4 bytes of at most 2G (the RAM at "
                                         "0x80000000 ends at the top of the 32-bit address space)"]
        status, _, err = run(capfd, "sim", loop_elf, "--ram-size", size)
        assert status == 2 and err.split(": ", 2)[2] == lines[0].split(": ", 2)[2] + "\n"
    status, lines = asm_lines(tmp_path, capfd, ".zero 1024\n", "--ram-size", "1K")
    assert (status, lines) == (0, [])                 # 1K is 1024 bytes for both commands
    status, lines = asm_lines(tmp_path, capfd, ".zero 1025\n", "--ram-size", "1K")
    assert status == 1 and "past the 1024 bytes" in lines[0]


def test_unterminated_block_comment_warns_as_gnu_does(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, "nop\n  /* unterminated\nnop\n")
    assert (status, lines) == (0, ["t.s:2:3: warning: end of file inside this /* comment: the "
                                   "rest of the file is part of it"])


def test_sim_refuses_a_non_elf_file_unless_told_raw(tmp_path, capfd):
    src = tmp_path / "loop.s"
    src.write_text(LOOP)
    status, _out, err = run(capfd, "sim", src)
    one_error(status, err, "sim", f"{src}: not an ELF file (no \\x7fELF magic); give --raw to "
                                  "load it as a raw binary image at 0x80000000")
    status, _, err = run(capfd, "sim", "--raw", src)
    assert status == 119 and err.startswith("spikekal sim: illegal instruction at pc 0x80000000")


# ---- tracebacks ------------------------------------------------------------------------------

def patched_elf(tmp_path, loop_elf, offset_of, fmt, value):
    raw = bytearray(loop_elf.read_bytes())
    phoff = struct.unpack_from("<I", raw, 28)[0]
    struct.pack_into(fmt, raw, offset_of(phoff), value)
    path = tmp_path / "bad.elf"
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.parametrize("where, fmt, value, message", [
    (lambda ph: ph + 16, "<I", 100, "segment at 0x80000000: file size 100 is larger than its "
                                    "memory size 4 (corrupt program header)"),
    (lambda ph: 44, "<H", 60000, "60000 program headers (1920000 bytes at offset 0x34) runs past "
                                 "the end of the"),
    (lambda ph: 42, "<H", 0, "program header size 0, expected 32 (corrupt ELF header)"),
    (lambda ph: 46, "<H", 7, "section header size 7, expected 40 (corrupt ELF header)"),
    (lambda ph: ph + 20, "<I", 0x8000_0004, "segment at 0x80000000: 2147483652 bytes run past "
                                            "the 32-bit address space"),
])
@pytest.mark.parametrize("command", ["sim", "disasm"])
def test_corrupt_elf_headers_are_errors(tmp_path, capfd, loop_elf, where, fmt, value, message,
                                        command):
    path = patched_elf(tmp_path, loop_elf, where, fmt, value)
    status, out, err = run(capfd, command, path)
    assert status == 2 and out == "" and err.startswith(f"spikekal {command}: error: {path}: "
                                                        f"{message}")
    assert err.count("\n") == 1


def test_unreadable_input_is_named(capfd):
    status, _, err = run(capfd, "disasm", "/proc/self/mem")
    one_error(status, err, "disasm", "cannot read /proc/self/mem: Input/output error")


def test_sim_trace_to_a_full_device_is_an_error_naming_it(capfd, loop_elf):
    status, _, err = run(capfd, "sim", loop_elf, "--max-insns", "100000", "--trace", "/dev/full",
                         "--trace-format", "text")
    one_error(status, err, "sim", "--trace /dev/full: cannot write: No space left on device")


@pytest.mark.parametrize("make, message", [
    (lambda p, elf: elf, "{b}: an ELF program, not a commit trace (spikekal sim PROGRAM --trace "
                         "FILE writes one)"),
    (lambda p, elf: _write(p / "rnd", bytes(range(256)) * 4),
     "{b}:2:118: byte 0x80 is not UTF-8 text (save the file as UTF-8)"),
    (lambda p, elf: _write(p / "cut.npz", b"PK\x03\x04" + bytes(100)), "{b}: not a commit-trace "
                                                                       ".npz ("),
])
def test_compare_refuses_what_is_not_a_trace(tmp_path, capfd, loop_elf, make, message):
    trace = tmp_path / "t.trace"
    assert run(capfd, "sim", loop_elf, "--max-insns", 5, "--trace", trace)[0] == 124
    bad = make(tmp_path, loop_elf)
    status, out, err = run(capfd, "compare", trace, bad)
    assert status == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("spikekal compare: error: " + message.format(b=bad))


def _write(path, data):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("values, options, message", [
    ([3.0] * 200, [], "column 'x' is constant: there is no noise to estimate; give --q and --r"),
    ([0.5 * i for i in range(200)], [], "column 'x' is a straight line (every second "
                                        "difference is zero): there is no noise to estimate; "
                                        "give --q and --r"),
    (noisy(scale=1e-200), [], "column 'x' varies by only "),
    (noisy(scale=1e300), [], "column 'x' reaches "),
])
def test_filter_degenerate_columns_name_the_column(tmp_path, capfd, values, options, message):
    path = trace_csv(tmp_path / "d.csv", values)
    status, _out, err = run(capfd, "filter", path, *options)
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"spikekal filter: error: {path}: {message}")


@pytest.mark.parametrize("values", [[3.0] * 200, [0.5 * i for i in range(200)],
                                    noisy(scale=1e-70), noisy(scale=1e70)])
def test_filter_fits_degenerate_columns_given_q_and_r_or_in_range(tmp_path, capfd, values):
    path = trace_csv(tmp_path / "d.csv", values)
    options = ["--q", "1", "--r", "1"] if np.ptp(values) in (0, 99.5) else []
    out_path = tmp_path / "est.csv"
    status, _, err = run(capfd, "filter", path, *options, "--out", out_path)
    assert (status, err) == (0, "")
    estimates = np.loadtxt(out_path, delimiter=",", skiprows=1)
    assert estimates.shape[0] == 200 and np.isfinite(estimates).all()


def test_filter_zero_observation_noise_is_refused(tmp_path, capfd):
    path = trace_csv(tmp_path / "d.csv", noisy())
    status, _, err = run(capfd, "filter", path, "--q", "0", "--r", "0")
    one_error(status, err, "filter", "--r must be a finite noise level > 0 (the filters need "
                                     "some observation noise), got 0.0")


def test_filter_field_over_the_csv_limit(tmp_path, capfd):
    path = tmp_path / "f.csv"
    path.write_text("t,x\n0," + "1" * 200_000 + "\n1,2\n2,3\n")
    status, _, err = run(capfd, "filter", path)
    one_error(status, err, "filter", f"{path}:2: field larger than field limit (131072)")


# ---- unclear or inconsistent messages ------------------------------------------------------

def test_asm_text_base_outside_the_ram(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, LOOP, "--text-base", "0x1000")
    assert (status, lines) == (2, ["spikekal asm: error: --text-base 0x1000: outside the RAM "
                                   "0x80000000..0x80040000 (--ram-size 256K)"])


def test_rept_error_is_not_followed_by_a_spurious_endr_error(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, ".rept x\nnop\n.endr\nnop\n")
    assert (status, lines) == (1, ["t.s:1:7: error: 'x' must be defined before this line (a "
                                   "constant is needed here)"])


def test_non_utf8_bytes_in_comments_and_strings_are_kept(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, b"nop # caf\xe9\n.ascii \"\xe9\\\xff\"\n")
    assert (status, lines) == (0, [])
    program = assemble([("t.s", b'.data\n.ascii "\xe9"'.decode("utf-8", "surrogateescape"))])
    assert program.image()[1] == b"\xe9"
    status, lines = asm_lines(tmp_path, capfd, b"nop\n  nop \xe9\n")
    assert (status, lines) == (1, ["t.s:2:7: error: byte 0xe9 is not UTF-8 text (such bytes may "
                                   "appear only in comments and strings)"])


def test_filter_accepts_a_utf8_bom_and_names_the_line_of_other_bytes(tmp_path, capfd):
    rows = "".join(f"{0.1 * i:.1f},{float(v)!r}\n" for i, v in enumerate(noisy()))
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbft,x\n" + rows.encode())
    status, out, err = run(capfd, "filter", bom)
    assert (status, err) == (0, "") and out.startswith(f"{bom}: 200 steps, dt 0.1 s")
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"t,x\n0.0,1\n0.1,caf\xe9\n")
    status, _, err = run(capfd, "filter", latin)
    one_error(status, err, "filter", f"{latin}:3:8: byte 0xe9 is not UTF-8 text (save the file "
                                     "as UTF-8)")


def test_disasm_of_a_directory_says_so(tmp_path, capfd):
    status, _, err = run(capfd, "disasm", tmp_path)
    one_error(status, err, "disasm", f"cannot read {tmp_path}: is a directory, not a file")


def test_sim_trace_dash_is_standard_output(tmp_path, capfd, loop_elf, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capfd, "sim", loop_elf, "--max-insns", 2, "--trace", "-",
                           "--trace-format", "text")
    assert status == 124 and out == "core   0: 3 0x80000000 (0x0000006f)\n" * 2
    assert sorted(os.listdir(tmp_path)) == ["loop.elf"]
    status, _, err = run(capfd, "sim", loop_elf, "--trace", "-")
    one_error(status, err, "sim", "--trace -: standard output takes only the text trace; add "
                                  "--trace-format text")


def test_an_interrupted_traced_run_keeps_text_and_npz_alike(tmp_path, capfd, loop_elf,
                                                            monkeypatch):
    import spikekal.api

    def engine(entry, segments, *, trace, **options):
        for k in range(70_000):          # more than one chunk of rows, then Ctrl-C
            trace.append((entry, 0x6F, 0, 0, 0, 0, 0, 0, 0, 0, 2 * k))
        raise KeyboardInterrupt
    monkeypatch.setattr(spikekal.api, "simulate", engine)
    trace = tmp_path / "run.trace"
    status, _, err = run(capfd, "sim", loop_elf, "--trace", trace)
    assert (status, err) == (130, "spikekal sim: interrupted\n")
    lines = trace.read_text().splitlines()
    with np.load(f"{trace}.npz") as data:
        assert data["records"].size == len(lines) == 70_000 and str(data["outcome"]) == ""


def test_trace_writer_text_and_npz_agree_whenever_it_stops(tmp_path):
    for rows in (0, 1, 65_535, 65_537):
        writer = TraceWriter(tmp_path / "t.log", tmp_path / "t.npz")
        for k in range(rows):
            writer.append((0x8000_0000, 0x13, 0, 0, 0, 0, 0, 0, 0, 0, k))
        writer.close()
        text = (tmp_path / "t.log").read_text().splitlines()
        with np.load(tmp_path / "t.npz") as data:
            assert data["records"].size == len(text) == rows


def lorenz_noise(tmp_path, scale):
    return trace_csv(tmp_path / "l.csv", scale * np.resize([0.5, -1.2, 2.2, 0.1, -0.7, 1.9,
                                                            -2.4, 0.8, 0.3, -1.1], 40))


def test_filter_a_model_the_data_does_not_fit_is_one_line(tmp_path, capfd):
    # found by fuzzing: Spike-Kal's set-up crashed on a diverged steady-state gain
    path = lorenz_noise(tmp_path, 3000.0)
    status, _, err = run(capfd, "filter", path, "--model", "lorenz")
    one_error(status, err, "filter", "the filters' steady-state Kalman gain diverges on this "
                                     "data (the model linearised at the first observation, dt "
                                     "0.1 s); check --model, the data's units and --q/--r")


def test_filter_a_diverging_method_is_a_warning_and_empty_cells(tmp_path, capfd):
    out_path = tmp_path / "est.csv"
    status, _out, err = run(capfd, "filter", lorenz_noise(tmp_path, 1.0), "--model", "lorenz",
                           "--out", out_path)
    assert status == 0 and err.splitlines() == [
        f"spikekal filter: warning: {name} diverged at step {step} (non-finite estimate); its "
        "estimates from there on are left empty" for name, step in (("Adaptive KF", 23),
                                                                     ("SNN Kalman", 11))]
    rows = list(csv.reader(out_path.open()))
    column = rows[0].index("Adaptive KF:X1")
    assert rows[23][column] != "" and all(row[column] == "" for row in rows[24:])  # step 23 on
