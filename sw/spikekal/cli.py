"""The ``spikekal`` command: one subcommand per module, listed in COMMANDS.

Each command module provides ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Modules keep heavy imports (amaranth, matplotlib) inside
``run`` so that ``spikekal --help`` stays fast. A ``UserError`` raised anywhere
becomes one line on stderr and its exit status (2 unless it says otherwise).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from spikekal.errors import UserError

COMMANDS = {
    "reproduce": "spikekal.reproduce",
    "filter": "spikekal.filter_csv",
    "asm": "spikekal.asm.cli",
    "disasm": "spikekal.disasm",
    "sim": "spikekal.sim",
    "bench": "spikekal.bench",
    "synth": "spikekal.hw.synth",
    "compare": "spikekal.compare",
}


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


DESCRIPTION = "spikekal: a hardware/software co-design simulator for Spike-Kal."


def version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("spikekal")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="spikekal", description=DESCRIPTION,
                     epilog="spikekal COMMAND --help explains one command.")
    parser.add_argument("--version", action="version", version=f"spikekal {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        print(f"spikekal {args.command}: error: {exc}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        print(f"spikekal {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
