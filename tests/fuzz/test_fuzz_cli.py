"""Fuzzing the command line: random arguments for every command (taken from the parser, so
a new command is fuzzed too), over real files, special paths and odd values. Each run
ends with a documented status and message; a failing run changes no file; no run
leaves a temporary file. Long work (a reproduction, an exploration, a synthesis, a
benchmark, a run on an RTL engine, compiling or running Spike-Kal firmware) is replaced
by a stub that stops the run as soon as it would begin: what is fuzzed is everything
before it (for synth: before the design is elaborated)."""
import argparse
import os
import tempfile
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


def _files() -> dict[str, bytes]:
    """The files every example starts from: a source, its ELF, its traces, a CSV."""
    program = assemble([("prog.s", SOURCE)])
    files = {"prog.s": SOURCE.encode(),
             "prog.elf": elf_bytes(program.entry, program.sections, program.symbols),
             "space.toml": b'scenarios = ["linear"]\nsteps = 60\n[hardware]\ntarget = "none"\n',
             "data.csv": b"t,x\n" + b"".join(f"{0.1 * i:.1f},{(-1) ** i * 0.3 + 0.2 * i:.3f}\n"
                                             .encode() for i in range(30))}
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
          "ice40", "--", "é"]


class WorkStarted(BaseException):
    """Raised by the stubs where long work would begin (not an ``Exception``: the
    dispatcher must not report it)."""


def _stop(*args, **kwargs):
    raise WorkStarted


@pytest.fixture(autouse=True)
def no_long_work(monkeypatch):
    import spikekal.api
    import spikekal.api.exploration
    import spikekal.api.tables
    import spikekal.commands.bench
    import spikekal.hw.export
    import spikekal.hw.synth

    monkeypatch.setattr(spikekal.api.tables, "open_runner", _stop)
    monkeypatch.setattr(spikekal.api.exploration, "open_runner", _stop)
    monkeypatch.setattr(spikekal.api, "compile_filter", _stop)
    monkeypatch.setattr(spikekal.api, "run_on_machine", _stop)
    monkeypatch.setattr(spikekal.hw.synth, "nfu_rtlil", _stop)
    monkeypatch.setattr(spikekal.hw.synth, "core_rtlil", _stop)
    monkeypatch.setattr(spikekal.commands.bench, "measure", _stop)
    simulate = spikekal.api.simulate

    def iss_only(entry, segments, *, engine="iss", **options):
        if engine in RTL_ENGINES:                # pysim, verilator: seconds to minutes
            raise WorkStarted
        return simulate(entry, segments, engine=engine, **options)
    monkeypatch.setattr(spikekal.api, "simulate", iss_only)
    monkeypatch.setattr(spikekal.hw.export, "design_verilog", _stop)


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
    return words


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def ends_as_documented(argv) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name, data in FILES.items():
            (root / name).write_bytes(data)
        (root / "dir").mkdir()
        before = _snapshot(root)
        cwd = os.getcwd()
        os.chdir(root)
        try:
            status, _, err = cli(argv, stdin=SOURCE.encode())
        except WorkStarted:
            return
        finally:
            os.chdir(cwd)
        assert_documented_end(argv[0], status, err, STATUSES.get(argv[0], (0, 2)))
        after = _snapshot(root)
        assert not [name for name in after if Path(name).name.startswith(TEMP_PREFIX)], after
        failed = status == 2 or (argv[0] == "asm" and status == 1)
        named = set(argv) | {f"{word}.npz" for word in argv}   # --trace FILE writes FILE.npz
        for name, data in after.items():
            if failed or name not in named:
                assert before.get(name) == data, f"{name} changed by a failing run"


@budgets(slow=2000)
def test_random_command_lines_end_as_documented(examples):
    run_property("cli-random", examples, command_line(), ends_as_documented)
