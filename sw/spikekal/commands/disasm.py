"""``spikekal disasm FILE``: a program disassembled in objdump's style
(``spikekal.toolchain.disasm``), or as re-assemblable source with ``--asm``."""
from __future__ import annotations

from spikekal.errors import UserError
from spikekal.numerals import to_int

HELP = "disassemble an ELF (or raw binary) in objdump's style, custom instructions by name"


def add_arguments(parser) -> None:
    parser.add_argument("file", help="ELF32 executable, or a raw binary with --raw")
    parser.add_argument("-M", dest="options", default="",
                        help="objdump-style options: no-aliases (canonical mnemonics only)")
    parser.add_argument("--raw", action="store_true", help="treat FILE as a raw binary")
    parser.add_argument("--base", default="0x80000000",
                        help="load address of a raw binary (default 0x80000000)")
    parser.add_argument("--asm", action="store_true",
                        help="print re-assemblable source (labels for targets) instead")


def _parse_options(text: str) -> bool:
    """``aliases`` flag from a comma-separated -M list."""
    aliases = True
    for option in filter(None, (o.strip() for o in text.split(","))):
        if option != "no-aliases":
            raise UserError(f"-M {option}: unknown option (allowed: no-aliases)")
        aliases = False
    return aliases


def run_command(args) -> int:
    from spikekal.api import disassemble

    aliases = _parse_options(args.options)
    try:
        base = to_int(args.base, 0)
    except ValueError:
        raise UserError(f"--base {args.base}: not an integer address") from None
    if not 0 <= base <= 0xFFFFFFFF:
        raise UserError(f"--base {args.base}: must be a 32-bit address")
    if args.asm and args.raw:
        raise UserError("--asm needs an ELF (sections and symbols), not --raw")
    print(disassemble(args.file, aliases=aliases, raw=args.raw, base=base, source=args.asm),
          end="")
    return 0
