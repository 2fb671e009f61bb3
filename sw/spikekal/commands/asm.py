"""``spikekal asm``: assemble GNU-syntax sources into an ELF, raw binary, hex file or listing."""
from __future__ import annotations

import sys

from spikekal.errors import UserError
from spikekal.files import Outputs, read_text
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE, parse_ram_size
from spikekal.numerals import to_int

HELP = "assemble RV32IM + NFU sources (GNU as syntax) into an ELF executable and images"


def _address(text: str) -> int:
    try:
        value = to_int(text, 0)
    except ValueError:
        raise UserError(f"--text-base {text!r}: expected an address such as 0x80000000") from None
    if value % 4 or not 0 <= value < 1 << 32:
        raise UserError(f"--text-base {text}: must be a 4-byte aligned 32-bit address")
    return value


def add_arguments(parser) -> None:
    parser.add_argument("sources", nargs="+", metavar="SRC",
                        help="assembly source files ('-' for standard input)")
    parser.add_argument("-o", "--output", metavar="OUT", help="ELF32 executable to write")
    parser.add_argument("--bin", metavar="FILE", help="raw binary image (from the lowest "
                        "section address, bss not included)")
    parser.add_argument("--hex", metavar="FILE", help="$readmemh file: 32-bit words, "
                        "@ word index from the RAM base")
    parser.add_argument("--listing", metavar="FILE", help="listing: address, words, source")
    parser.add_argument("--text-base", default="0x80000000", metavar="ADDR",
                        help="address of .text (default 0x80000000, the RAM base)")
    parser.add_argument("--ram-size", default=f"{DEFAULT_RAM_SIZE // 1024}K", metavar="SIZE",
                        help="RAM size the program must fit in: bytes, 0x hex, or K/M/G "
                             "(default 256K), as spikekal sim takes it")
    parser.epilog = "Any output may be '-' for standard output."


MODES = {"-o": "wb", "--bin": "wb", "--hex": "w", "--listing": "w"}


def _contents(flag: str, program):
    from spikekal.toolchain.asm import output
    from spikekal.toolchain.elf import elf_bytes

    if flag == "-o":
        return elf_bytes(program.entry, program.sections, program.symbols)
    if flag == "--bin":
        return output.raw_binary(program)
    return output.readmemh(program) if flag == "--hex" else output.listing(program)


def _read_sources(names: list[str]) -> list[tuple[str, str]]:
    """(name, text) of each source; bytes that are not UTF-8 are kept (as GNU as does,
    they may sit in comments and strings) and reported with their line elsewhere."""
    return [("<stdin>" if name == "-" else name, read_text(name, errors="surrogateescape"))
            for name in names]


def run_command(args) -> int:
    from spikekal.toolchain.asm import AsmError, assemble

    ram_size = parse_ram_size(args.ram_size)
    text_base = _address(args.text_base)
    if not RAM_BASE <= text_base < RAM_BASE + ram_size:
        raise UserError(f"--text-base {args.text_base}: outside the RAM {RAM_BASE:#x}.."
                        f"{RAM_BASE + ram_size:#x} (--ram-size {args.ram_size})")
    requested = [(flag, path) for flag, path in (("-o", args.output), ("--bin", args.bin),
                                                 ("--hex", args.hex), ("--listing", args.listing))
                 if path is not None]
    if not requested:
        raise UserError("no output requested: give -o OUT (ELF), --bin, --hex or --listing")
    with Outputs(inputs=args.sources) as outputs:
        files = [(flag, outputs.add(flag, path, MODES[flag])) for flag, path in requested]
        try:
            program = assemble(_read_sources(args.sources), text_base=text_base,
                               ram_size=ram_size)
        except AsmError as exc:
            outputs.discard()
            for diag in exc.diagnostics:
                print(_shown(diag), file=sys.stderr)
            return 1
        for diag in program.warnings:
            print(_shown(diag), file=sys.stderr)
        for flag, out in files:
            out.file.write(_contents(flag, program))
    return 0


def _shown(diag) -> str:
    """A diagnostic line: ``file:line:col: ...``, or ``spikekal asm: ...`` when it is
    about the whole program."""
    return str(diag) if diag.file is not None else f"spikekal asm: {diag}"
