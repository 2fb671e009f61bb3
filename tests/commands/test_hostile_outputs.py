"""Outputs under hostile conditions: an output that is an input, an empty path, outputs
checked before the work, SIGTERM and SIGHUP, a reader that closes early.

One test per row of the "Outputs, signals and pipes" table of docs/robustness.md. Each
asserts that nothing a user wrote is lost, outputs are whole or absent, no hidden
temporary (``.spikekal-*``) is left, and the status and the one line said. Signals and
pipes are delivered for real: to this process, with the dispatcher's handlers in place
(in-process, so fast), and to a child process in the slow suite.
"""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.files import TEMP_PREFIX


def run(capfd, *argv):
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exc:
        assert isinstance(exc.code, int)
        status = exc.code
    out, err = capfd.readouterr()
    return status, out, err


def one_error(status, err, prog, expected):
    assert (status, err) == (2, f"spikekal {prog}: error: {expected}\n")


def temporaries(folder):
    return list(folder.rglob(f"{TEMP_PREFIX}*"))


def observations(path, n=60):
    rng = np.random.default_rng(1)
    x = 0.1 * np.arange(n) + rng.standard_normal(n)
    path.write_text("t,x\n" + "".join(f"{0.1 * i:.1f},{float(v)!r}\n" for i, v in enumerate(x)))
    return path


# ---- outputs that are inputs, empty paths, checked first -----------------------------------

def test_run_refuses_an_output_folder_holding_its_input(tmp_path, capfd, monkeypatch):
    import spikekal.api.machine

    folder = tmp_path / "D"
    folder.mkdir()
    obs = observations(folder / "steps.csv")
    before = obs.read_bytes()
    monkeypatch.setattr(spikekal.api.machine, "run_on_machine", lambda *a, **k: pytest.fail("ran"))
    status, _, err = run(capfd, "run", "linear", "--obs", obs, "--out", folder)
    one_error(status, err, "run", f"--out {folder}/steps.csv: is the same file as the input "
                                  f"{obs}; refusing to overwrite it")
    assert obs.read_bytes() == before and sorted(os.listdir(folder)) == ["steps.csv"]
    linked = tmp_path / "E"
    linked.mkdir()
    os.link(obs, linked / "run.json")                       # the same file by identity
    status, _, err = run(capfd, "run", "linear", "--obs", obs, "--out", linked)
    one_error(status, err, "run", f"--out {linked}/run.json: is the same file as the input "
                                  f"{obs}; refusing to overwrite it")
    assert obs.read_bytes() == before


def test_run_checks_every_output_before_the_run(tmp_path, capfd, monkeypatch):
    import spikekal.api.machine

    folder = tmp_path / "D"
    (folder / "steps.csv").mkdir(parents=True)
    monkeypatch.setattr(spikekal.api.machine, "run_on_machine", lambda *a, **k: pytest.fail("ran"))
    status, _, err = run(capfd, "run", "linear", "--out", folder)
    one_error(status, err, "run", f"--out {folder}/steps.csv: is a directory, not a file")
    assert sorted(os.listdir(folder)) == ["steps.csv"] and not temporaries(tmp_path)


@pytest.mark.parametrize("argv, message", [
    (["run", "linear", "--out", ""], "--out '': an empty path names no folder"),
    (["filter", "{csv}", "--out", ""], "--out '': an empty path names no file"),
    (["compile", "linear", "-o", ""], "-o '': an empty path names no file"),
    (["reproduce", "linear", "--out", ""], "--out '': an empty path names no folder"),
    (["sim", "{csv}", "--trace", ""], "--trace '': an empty path names no file"),
    (["disasm", ""], "cannot read '': an empty path names no file"),
    (["compare", "", "{csv}"], "cannot read '': an empty path names no file"),
])
def test_an_empty_path_is_an_error(tmp_path, capfd, argv, message):
    csv = observations(tmp_path / "o.csv")
    status, _, err = run(capfd, *(word.format(csv=csv) for word in argv))
    one_error(status, err, argv[0], message)
    assert sorted(os.listdir(tmp_path)) == ["o.csv"]


@pytest.mark.parametrize("out", ["missing/figures.json", "/proc/self/figures.json"])
def test_bench_run_checks_out_before_the_work(tmp_path, capfd, monkeypatch, out):
    import spikekal.api.bench

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(spikekal.api.bench, "bench_costs", lambda **k: pytest.fail("worked"))
    status, _, err = run(capfd, "bench", "run", "--out", out)
    assert status == 2 and err.count("\n") == 1
    assert err.startswith(f"spikekal bench: error: --out {out}: ")


@pytest.mark.parametrize("argv, message", [
    (["iss", "--out", "x.json"],
     "--out goes with bench run or scaling only (bench iss does not read it)"),
    (["nfu", "--insns", "5000"], "--insns goes with bench iss only (bench nfu does not read it)"),
    (["iss", "--build"], "--build goes with bench verilator only (bench iss does not read it)"),
])
def test_bench_options_a_target_does_not_read_are_errors(tmp_path, capfd, monkeypatch, argv,
                                                         message):
    monkeypatch.chdir(tmp_path)
    one_error(*run(capfd, "bench", *argv)[::2], "bench", message)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv, message", [
    (["sim", "{elf}", "--trace-format", "npz"], "--trace-format goes with --trace FILE (there "
                                                "is no trace to write)"),
    (["reproduce", "linear", "--plot", "--sweep", "--out", "R"], "--plot goes with the main "
                                                                 "table: the sweep (--sweep) "
                                                                 "draws no figures"),
])
def test_options_that_would_be_ignored_are_errors(tmp_path, capfd, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.elf").write_bytes(b"\x7fELF")
    one_error(*run(capfd, *(word.format(elf="p.elf") for word in argv))[::2], argv[0], message)
    assert os.listdir(tmp_path) == ["p.elf"]


def test_bench_run_writes_its_figures_whole(tmp_path, capfd, monkeypatch):
    import json

    import spikekal.api
    import spikekal.commands.bench

    class Figures:
        def to_json(self):
            return {"figures": 1}
    monkeypatch.setattr(spikekal.api, "bench_costs", lambda **k: Figures())
    monkeypatch.setattr(spikekal.api, "full_run_seconds", lambda repeat: [1.0] * repeat)
    monkeypatch.setattr(spikekal.commands.bench, "report", lambda figures: "the tables")
    out = tmp_path / "f.json"
    status, text, _ = run(capfd, "bench", "run", "--repeat", "1", "--out", out)
    assert status == 0 and f"wrote {out}" in text
    assert json.loads(out.read_text()) == {"figures": 1, "full_linear_run_seconds": [1.0]}


# ---- signals --------------------------------------------------------------------------------

def kill_self(signum):
    """Deliver ``signum`` to this process and wait for its handler to act."""
    os.kill(os.getpid(), signum)
    time.sleep(5)
    raise AssertionError("the signal was not handled")


@pytest.mark.parametrize("name, status", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_sigterm_and_sighup_leave_no_temporary_and_no_partial_output(tmp_path, capfd,
                                                                     monkeypatch, name,
                                                                     status):
    import spikekal.api

    elf = tmp_path / "fw.elf"
    elf.write_bytes(b"the earlier firmware")
    monkeypatch.setattr(spikekal.api, "compile_filter",
                        lambda *a, **k: kill_self(getattr(signal, name)))
    result = run(capfd, "compile", "linear", "-o", elf, "-S", tmp_path / "fw.s")
    assert result[::2] == (status, f"spikekal compile: terminated by {name}\n")
    assert sorted(os.listdir(tmp_path)) == ["fw.elf"]
    assert elf.read_bytes() == b"the earlier firmware"
    assert signal.getsignal(getattr(signal, name)) is not None    # Python's own handler back


def test_sigterm_keeps_a_whole_trace_of_what_ran(tmp_path, capfd, monkeypatch, ):
    import spikekal.api
    from spikekal.toolchain.asm import assemble
    from spikekal.toolchain.elf import write_elf

    program = assemble([("loop.s", "loop: j loop\n")])
    elf = tmp_path / "loop.elf"
    write_elf(elf, program.entry, program.sections, program.symbols)

    def engine(entry, segments, *, trace, **options):
        for k in range(70_000):
            trace.append((entry, 0x6F, 0, 0, 0, 0, 0, 0, 0, 0, 2 * k))
        kill_self(signal.SIGTERM)
    monkeypatch.setattr(spikekal.api, "simulate", engine)
    trace = tmp_path / "run.trace"
    status, _, err = run(capfd, "sim", elf, "--trace", trace, "--host-trace", tmp_path / "h")
    assert (status, err) == (143, "spikekal sim: terminated by SIGTERM\n")
    with np.load(f"{trace}.npz") as data:
        assert data["records"].size == len(trace.read_text().splitlines()) == 70_000
    assert sorted(os.listdir(tmp_path)) == ["loop.elf", "run.trace", "run.trace.npz"]


@pytest.mark.slow
@pytest.mark.parametrize("name, status", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_a_signal_to_a_real_compile_leaves_no_temporary(tmp_path, name, status):
    """The observations come through a FIFO nobody writes to, so the compile waits with
    both outputs open for as long as the test takes to signal it (no race with a fast
    compile on a busy machine)."""
    os.mkfifo(tmp_path / "obs.csv")
    proc = subprocess.Popen([sys.executable, "-m", "spikekal", "compile", "linear", "--obs",
                             "obs.csv", "-o", "fw.elf", "-S", "fw.s"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(temporaries(tmp_path)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the compile ended before it read its observations"
        assert len(temporaries(tmp_path)) == 2
        proc.send_signal(getattr(signal, name))
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert (proc.returncode, err) == (status, f"spikekal compile: terminated by {name}\n")
    assert os.listdir(tmp_path) == ["obs.csv"]


# ---- a reader that closes early -------------------------------------------------------------

@pytest.fixture
def closed_stdout(monkeypatch):
    """Standard output a pipe whose reader has gone (writes raise BrokenPipeError)."""
    read, write = os.pipe()
    os.close(read)
    stream = os.fdopen(write, "w", buffering=1)
    monkeypatch.setattr(sys, "stdout", stream)
    yield stream
    stream.close = lambda: None           # its descriptor may point at /dev/null by now
    os.close(write)


def test_a_closed_pipe_does_not_lose_the_files_still_to_write(tmp_path, closed_stdout, capfd):
    csv = observations(tmp_path / "in.csv", 200)
    out = tmp_path / "o.csv"
    status = main(["filter", str(csv), "--out", str(out)])
    assert status == 0 and capfd.readouterr().err == ""
    rows = out.read_text().splitlines()
    assert len(rows) == 201 and rows[0].startswith("t,KF:x,KF:Vx")
    assert not temporaries(tmp_path)


def test_a_closed_pipe_ends_a_command_with_nothing_else_to_write(tmp_path, closed_stdout,
                                                                capfd, monkeypatch):
    import spikekal.toolchain.disasm

    calls = []
    real = spikekal.toolchain.disasm.disassemble_file
    monkeypatch.setattr(spikekal.toolchain.disasm, "disassemble_file",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    (tmp_path / "x.bin").write_bytes(bytes(64))
    assert main(["disasm", "--raw", str(tmp_path / "x.bin")]) == 0
    assert capfd.readouterr().err == "" and calls == [1]


@pytest.mark.slow
@pytest.mark.parametrize("argv, written", [
    (["filter", "in.csv", "--out", "o.csv"], ["o.csv"]),
    (["run", "linear", "--steps", "120", "--out", "D"], ["D/run.json", "D/steps.csv",
                                                         "D/steps.npz"]),
    (["reproduce", "linear", "--seeds", "1", "--steps", "60", "--jobs", "1", "--out", "R",
      "--plot"], ["R/linear.json", "R/linear-trajectories.png", "R/linear-gain.png"]),
])
def test_a_real_reader_that_closes_early_loses_no_file(tmp_path, argv, written):
    observations(tmp_path / "in.csv", 200)
    proc = subprocess.Popen([sys.executable, "-m", "spikekal", *argv], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    proc.stdout.close()                                       # | true
    assert proc.wait(timeout=300) == 0
    assert all((tmp_path / name).stat().st_size > 0 for name in written)
    assert not temporaries(tmp_path)
