"""Fuzzing the command line: random arguments for every command (taken from the parser, so
a new command is fuzzed too), over real files, special paths and odd values (extreme
floats, digits that are not ASCII, ``1_000``). Each run ends with a documented status
and message; a failing run changes no file; no run leaves a temporary file. Long work
(a reproduction, an exploration, a synthesis, a benchmark, a run on an RTL engine,
compiling or running Spike-Kal firmware) is replaced by a stub that stops the run as
soon as it would begin: what is fuzzed is everything before it (for synth: before the
design is elaborated).

Some examples end otherwise: the stub delivers SIGTERM or SIGHUP to the process where
the work would begin (status 128 + the signal, one line, no temporary, no file changed
but a kept trace), or standard output is a pipe whose reader has gone (the files the
command writes are the same as with an open standard output: a closed pipe loses none).
"""
import argparse
import os
import signal
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import strategies as st

from spikekal.toolchain.asm import assemble
from spikekal.engines.simulate import RTL_ENGINES
from spikekal.commands.cli import COMMANDS, build_parser
from spikekal.toolchain.elf import elf_bytes
from spikekal.files import TEMP_PREFIX
from tests.support.fuzzing import assert_documented_end, budgets, cli, run_property

STATUSES = {"asm": (0, 1, 2), "sim": range(256), "compare": (0, 1, 2)}
SOURCE = "_start: li a0, 3\nli a7, 93\necall\n"


MODEL = b"""[model]
states = ["x", "v"]
observations = ["x"]
dt = 0.1
F = [[1, "dt"], [0, 1]]
H = [[1, 0]]
Q = [[0.001, 0], [0, 0.01]]
R = [[0.09]]
x0 = [0, 0]
P0 = { diagonal = [1, 1] }
[simulation]
steps = 30
"""


def _files() -> dict[str, bytes]:
    """The files every example starts from: a source, its ELF, its traces, a CSV, a model
    file (its observation is the CSV's column)."""
    program = assemble([("prog.s", SOURCE)])
    files = {"prog.s": SOURCE.encode(),
             "prog.elf": elf_bytes(program.entry, program.sections, program.symbols),
             "space.toml": b'scenarios = ["linear"]\nsteps = 60\n[hardware]\nmeasure = "none"\n',
             "data.csv": b"t,x\n" + b"".join(f"{0.1 * i:.1f},{(-1) ** i * 0.3 + 0.2 * i:.3f}\n"
                                             .encode() for i in range(30)),
             "model.toml": MODEL}
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "prog.elf").write_bytes(files["prog.elf"])
        assert cli(["sim", Path(tmp, "prog.elf"), "--trace", Path(tmp, "a.trace")])[0] == 3
        for name in ("a.trace", "a.trace.npz"):
            files[name] = (Path(tmp) / name).read_bytes()
    return files


FILES = _files()
# Files twice as often as other paths; /dev/full (read: 64 MiB of zeros) seldom.
PATHS = list(FILES) * 2 + ["dir", "missing", "dir/x", "new.out", "missing/x", "-", "/dev/null",
                           "/proc/self", ""]
RARE_PATHS = ["/dev/full", "/dev/zero"]
VALUES = ["0", "1", "-1", "8", "1000", "1e400", "nan", "0x10", "256K", "4G", "99999999999",
          "text", "npz", "both", "iss", "pysim", "nfu", "core", "linear", "all", "no-aliases",
          "ice40", "--", "é", "1e300", "1e-300", "-1e300", "1e75", "1_000", "\u0661\u0662",
          "\u00b2", "0x1_0", "\uff18", "0xfffffffe"]


class WorkStarted(BaseException):
    """Raised by the stubs where long work would begin (not an ``Exception``: the
    dispatcher must not report it)."""


# How the stubs end a run: raise WorkStarted, or deliver this signal to the process
# (and say they did).
ENDING: dict = {"signal": None, "delivered": False}
SIGNAL_STATUS = {signal.SIGTERM: 143, signal.SIGHUP: 129}


def _stop(*args, **kwargs):
    if ENDING["signal"] is not None:
        ENDING["delivered"] = True
        os.kill(os.getpid(), ENDING["signal"])
        time.sleep(5)                      # the dispatcher's handler raises meanwhile
    raise WorkStarted


@pytest.fixture(autouse=True)
def no_long_work(monkeypatch):
    import spikekal.api
    import spikekal.api.exploration
    import spikekal.api.designs
    import spikekal.api.tables
    import spikekal.commands.bench
    import spikekal.hw.export
    import spikekal.hw.synth

    monkeypatch.setattr(spikekal.api.tables, "open_runner", _stop)
    monkeypatch.setattr(spikekal.api.exploration, "open_runner", _stop)
    monkeypatch.setattr(spikekal.api, "compile_filter", _stop)
    monkeypatch.setattr(spikekal.api, "run_on_machine", _stop)
    monkeypatch.setattr(spikekal.hw.synth, "rtlil_of", _stop)
    monkeypatch.setattr(spikekal.commands.bench, "measure", _stop)
    simulate = spikekal.api.simulate

    def iss_only(entry, segments, *, engine="iss", **options):
        if engine in RTL_ENGINES:                # pysim, verilator: seconds to minutes
            raise WorkStarted
        return simulate(entry, segments, engine=engine, **options)
    monkeypatch.setattr(spikekal.api, "simulate", iss_only)
    monkeypatch.setattr(spikekal.hw.export, "design_verilog", _stop)
    monkeypatch.setattr(spikekal.api.designs, "component", _stop)


def _arguments() -> dict:
    """Per command, its positional and optional arguments as argparse knows them."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: ([a for a in command._actions if not a.option_strings],
                   [a for a in command._actions if a.option_strings and a.dest != "help"])
            for name, command in sub.choices.items()}


ARGUMENTS = _arguments()
INTS, FLOATS = ["1", "3", "8", "0", "1000"], ["0.5", "1", "2.5", "0"]
NUMBERS = INTS + FLOATS + ["-1", "1e400", "nan", "0x10", "99999999999"]
# Hypothesis favours the first element of a choice: the usual case comes first.
USUALLY = [True] * 9 + [False]


def _value(draw, action):
    """A value for ``action``: mostly one it accepts, sometimes anything."""
    if not draw(st.sampled_from(USUALLY)):
        return draw(st.sampled_from(PATHS + VALUES + NUMBERS + RARE_PATHS))
    if action.choices:
        return str(draw(st.sampled_from(sorted(map(str, action.choices)))))
    if action.type in (int, float):
        return draw(st.sampled_from(INTS if action.type is int else FLOATS))
    return draw(st.sampled_from(PATHS + ["256K", "0x80000000"]))


@st.composite
def command_line(draw):
    command = draw(st.sampled_from(sorted(COMMANDS)))
    positionals, optionals = ARGUMENTS[command]
    words = [command]
    for action in positionals:
        count = draw(st.integers(1, 3)) if action.nargs == "+" else 1
        words += [_value(draw, action) for _ in range(count)]
    for action in draw(st.lists(st.sampled_from(optionals), min_size=1, max_size=4)
                       if optionals else st.just([])):
        words.append(draw(st.sampled_from(action.option_strings)))
        if action.nargs != 0:
            words.append(_value(draw, action))
    if not draw(st.sampled_from(USUALLY)):
        words.insert(draw(st.integers(1, len(words))), draw(st.sampled_from(PATHS + VALUES)))
    if command == "sim":
        words += ["--max-insns", "20000"]          # a raw text run never loops for long
    ending = draw(st.sampled_from(USUALLY + ["SIGTERM", "SIGHUP", "closed stdout"]))
    return words, ending if isinstance(ending, str) else None


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _run_in(root: Path, argv, closed: bool = False):
    """(status, stderr, files after) of ``argv`` run in ``root`` (prepared by _prepare)."""
    cwd = os.getcwd()
    os.chdir(root)
    try:
        status, _, err = cli(argv, stdin=SOURCE.encode(), closed_stdout=closed)
    finally:
        os.chdir(cwd)
    return status, err, _snapshot(root)


def _prepare(root: Path) -> dict[str, bytes]:
    for name, data in FILES.items():
        (root / name).write_bytes(data)
    (root / "dir").mkdir()
    return _snapshot(root)


def ends_as_documented(case) -> None:
    argv, ending = case
    signals = {"SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP}
    ENDING.update(signal=signals.get(ending), delivered=False)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            before = _prepare(root)
            try:
                status, err, after = _run_in(root, argv, closed=ending == "closed stdout")
            except WorkStarted:
                return
            assert not [n for n in after if Path(n).name.startswith(TEMP_PREFIX)], after
            signalled = ENDING["delivered"]
            if signalled:
                assert (status, err) == (SIGNAL_STATUS[signals[ending]],
                                         f"spikekal {argv[0]}: terminated by {ending}\n"), err
            else:
                assert_documented_end(argv[0], status, err, STATUSES.get(argv[0], (0, 2)))
            failed = status == 2 or (argv[0] == "asm" and status == 1) or signalled
            named = set(argv) | {f"{word}.npz" for word in argv}   # --trace FILE: FILE.npz
            kept = signalled and argv[0] == "sim"                  # traces kept, whole
            for name, data in after.items():
                if (failed and not kept) or name not in named:
                    assert before.get(name) == data, f"{name} changed by a failing run"
            if ending == "closed stdout":
                _same_files_with_an_open_stdout(argv, status, after)
    finally:
        ENDING.update(signal=None, delivered=False)


def _same_files_with_an_open_stdout(argv, status: int, after: dict[str, bytes]) -> None:
    """A closed pipe loses no file: the command writes what it writes with an open
    standard output (its status may be 0 instead, having stopped when nothing was left
    to write but standard output)."""
    with tempfile.TemporaryDirectory() as tmp:
        _prepare(Path(tmp))
        try:
            open_status, _, open_after = _run_in(Path(tmp), argv)
        except WorkStarted:
            return
    assert open_after == after, sorted(set(open_after.items()) ^ set(after.items()))
    assert status in (open_status, 0), (status, open_status)


@budgets(slow=2000)
def test_random_command_lines_end_as_documented(examples):
    run_property("cli-random", examples, command_line(), ends_as_documented)
