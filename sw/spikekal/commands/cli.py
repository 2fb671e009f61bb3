"""The ``spikekal`` command: one subcommand per module, listed in COMMANDS.

Each command module provides ``HELP`` (one line), ``add_arguments(parser)`` and
``run_command(args) -> int``; it reads its inputs with ``spikekal.files.read_*`` and writes
every output through ``spikekal.files.Outputs``. Modules keep heavy imports
(amaranth, matplotlib) inside ``run_command`` so that ``spikekal --help`` stays fast.

``main`` turns every way a run can end into one line on stderr and a documented
exit status (docs/architecture.md, "Command line"): a ``UserError`` is
``spikekal CMD: error: ...`` (status 2 unless it says otherwise); Ctrl-C at any
moment, imports included, is ``spikekal CMD: interrupted`` and 130, and SIGTERM or
SIGHUP is ``terminated by SIGTERM`` and 128 + its number, with the outputs cleaned up
alike; a standard output that cannot take the output (a full disk) is an error naming
it, and a closed one ends the command only when it has no files left to write
(``spikekal.files``); anything else is a bug, reported as ``internal error`` with its
place and status 70 (``SPIKEKAL_TRACEBACK=1`` shows the traceback instead). Warnings
are held and shown after a run, one line each, unless it ended with an error.
Options of ``type=int`` or ``type=float`` read plain ASCII numbers (``spikekal.numerals``).
"""
from __future__ import annotations

import contextlib
import sys

from spikekal.errors import Terminated, UserError

COMMANDS = {
    "reproduce": "spikekal.commands.reproduce",
    "filter": "spikekal.commands.filter",
    "asm": "spikekal.commands.asm",
    "disasm": "spikekal.commands.disasm",
    "sim": "spikekal.commands.sim",
    "bench": "spikekal.commands.bench",
    "synth": "spikekal.commands.synth",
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

    from spikekal import numerals

    class Parser(argparse.ArgumentParser):
        """argparse that reports usage errors as one line with exit status 2, and reads
        ``type=int``/``type=float`` options as plain ASCII numbers (``spikekal.numerals``:
        not ``1_000``, not other scripts' digits)."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.register("type", int, numerals.to_int)
            self.register("type", float, numerals.to_float)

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
        held = _HeldWarnings()
        with _stop_signals(), held:
            from spikekal import files

            args = build_parser().parse_args(argv)
            prog = held.prog = f"spikekal {args.command}"
            with files.guarded_stdout():
                status = int(args._run_command(args) or 0)
        held.show()
        return status
    except UserError as exc:
        _say(f"{prog}: error: {exc}")
        return exc.status
    except Terminated as exc:
        _say(f"{prog}: terminated by {exc.name}")
        return 128 + exc.signum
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


@contextlib.contextmanager
def _stop_signals():
    """While a command runs, SIGTERM and SIGHUP end it as Ctrl-C does (``Terminated`` is a
    ``KeyboardInterrupt``): its temporary outputs are removed, a kept trace is whole, and
    the status is 128 + the signal's number. Python's own handlers come back after."""
    import signal

    def stop(signum, frame):
        raise Terminated(signum, signal.Signals(signum).name)

    saved = {}
    for name in ("SIGTERM", "SIGHUP"):
        number = getattr(signal, name, None)
        if number is None:
            continue
        try:
            saved[number] = signal.signal(number, stop)
        except ValueError:           # not the main thread: signals stay as they are
            break
    try:
        yield
    finally:
        for number, handler in saved.items():
            signal.signal(number, handler)


class _HeldWarnings(contextlib.AbstractContextManager):
    """Warnings (NumPy's overflow warnings, say) held while a command runs: shown after a
    run that ends normally, as ``spikekal CMD: warning: TEXT (FILE:LINE)``, once each;
    dropped when it ends with an error line, which says what went wrong."""

    def __init__(self):
        import warnings

        self.prog, self.lines = "spikekal", []
        self._catch = warnings.catch_warnings()

    def __enter__(self):
        import warnings

        self._catch.__enter__()
        warnings.showwarning = self._hold
        return self

    def __exit__(self, *exc):
        return self._catch.__exit__(*exc)

    def _hold(self, message, category, filename, lineno, file=None, line=None) -> None:
        text = f"{self.prog}: warning: {message} ({_short(filename)}:{lineno})"
        if text not in self.lines:
            self.lines.append(text)

    def show(self) -> None:
        for text in self.lines:
            _say(text)


def _say(line: str) -> None:
    with contextlib.suppress(OSError):
        print(line, file=sys.stderr)


def _place(exc: BaseException) -> str:
    """``spikekal/elf.py:245``: where the exception was raised, for a bug report."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "unknown place"
    return f"{_short(frames[-1].filename)}:{frames[-1].lineno}"


def _short(filename: str) -> str:
    """A source file as a bug report names it: from ``spikekal/`` on, or the part after
    ``site-packages/`` for another package."""
    for marker, skip in (("spikekal", 0), ("site-packages/", len("site-packages/"))):
        at = filename.rfind(marker)
        if at >= 0:
            return filename[at + skip:]
    return filename
