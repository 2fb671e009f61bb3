"""The ``spikekal`` command: one subcommand per module, listed in COMMANDS.

Each command module provides ``HELP`` (one line), ``add_arguments(parser)`` and
``run_command(args) -> int``; it reads its inputs with ``spikekal.files.read_*`` and writes
every output through ``spikekal.files.Outputs``. Modules keep heavy imports
(amaranth, matplotlib) inside ``run_command`` so that ``spikekal --help`` stays fast.

``main`` turns every way a run can end into one line on stderr and a documented
exit status (docs/architecture.md, "Command line"): a ``UserError`` is
``spikekal CMD: error: ...`` (status 2 unless it says otherwise); Ctrl-C at any
moment, imports included, is ``spikekal CMD: interrupted`` and 130; a standard
output that cannot take the output (a full disk) is an error naming it; anything
else is a bug, reported as ``internal error`` with its place and status 70
(``SPIKEKAL_TRACEBACK=1`` shows the traceback instead).
"""
from __future__ import annotations

import contextlib
import sys

from spikekal.errors import UserError

COMMANDS = {
    "reproduce": "spikekal.commands.reproduce",
    "filter": "spikekal.commands.filter",
    "asm": "spikekal.commands.asm",
    "disasm": "spikekal.commands.disasm",
    "sim": "spikekal.commands.sim",
    "bench": "spikekal.commands.bench",
    "synth": "spikekal.hw.synth",
    "export": "spikekal.commands.export",
    "compare": "spikekal.commands.compare",
    "compile": "spikekal.commands.compile",
    "run": "spikekal.commands.run",
    "explore": "spikekal.commands.explore",
}

INTERRUPTED = 130      # 128 + SIGINT, what a shell reports for a command stopped by Ctrl-C
INTERNAL_ERROR = 70    # EX_SOFTWARE (sysexits.h): a bug, not bad input

DESCRIPTION = "spikekal: a hardware/software co-design simulator for Spike-Kal."


def version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("spikekal")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser():
    import argparse
    import importlib

    class Parser(argparse.ArgumentParser):
        """argparse that reports usage errors as one line with exit status 2."""

        def error(self, message):
            self.exit(2, f"{self.prog}: error: {message}\n")

    parser = Parser(prog="spikekal", description=DESCRIPTION,
                    epilog="spikekal COMMAND --help explains one command.")
    parser.add_argument("--version", action="version", version=f"spikekal {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run_command=module.run_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    prog = "spikekal"
    try:
        from spikekal import files

        args = build_parser().parse_args(argv)
        prog = f"spikekal {args.command}"
        with files.guarded_stdout():
            return int(args._run_command(args) or 0)
    except UserError as exc:
        _say(f"{prog}: error: {exc}")
        return exc.status
    except KeyboardInterrupt:
        _say(f"{prog}: interrupted")
        return INTERRUPTED
    except BrokenPipeError:          # the reader went away (``| head``): nothing to report
        return 0
    except OSError as exc:
        _say(f"{prog}: error: {exc.filename or 'input/output'}: {exc.strerror or exc}")
        return 2
    except Exception as exc:
        import os
        if os.environ.get("SPIKEKAL_TRACEBACK"):
            raise
        _say(f"{prog}: internal error: {type(exc).__name__}: {exc} ({_place(exc)}); please "
             "report it (SPIKEKAL_TRACEBACK=1 shows the traceback)")
        return INTERNAL_ERROR


def _say(line: str) -> None:
    with contextlib.suppress(OSError):
        print(line, file=sys.stderr)


def _place(exc: BaseException) -> str:
    """``spikekal/elf.py:245``: where the exception was raised, for a bug report."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "unknown place"
    filename, line = frames[-1].filename, frames[-1].lineno
    marker = filename.rfind("spikekal")
    return f"{filename[marker:] if marker >= 0 else filename}:{line}"
