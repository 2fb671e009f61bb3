"""``spikekal asm``: assemble GNU-syntax sources into an ELF, raw binary, hex file or listing."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from spikekal.errors import UserError

HELP = "assemble RV32IM + NFU sources (GNU as syntax) into an ELF executable and images"


def _address(text: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise UserError(f"--text-base {text!r}: expected an address such as 0x80000000")
    if value % 4 or not 0 <= value < 1 << 32:
        raise UserError(f"--text-base {text}: must be a 4-byte aligned 32-bit address")
    return value


def add_arguments(parser) -> None:
    parser.add_argument("sources", nargs="+", metavar="SRC", help="assembly source files")
    parser.add_argument("-o", "--output", metavar="OUT", help="ELF32 executable to write")
    parser.add_argument("--bin", metavar="FILE", help="raw binary image (from the lowest "
                        "section address, bss not included)")
    parser.add_argument("--hex", metavar="FILE", help="$readmemh file: 32-bit words, "
                        "@ word index from the RAM base")
    parser.add_argument("--listing", metavar="FILE", help="listing: address, words, source "
                        "('-' for standard output)")
    parser.add_argument("--text-base", default="0x80000000", metavar="ADDR",
                        help="address of .text (default 0x80000000, the RAM base)")
    parser.add_argument("--ram-size", type=int, default=256, metavar="KIB",
                        help="RAM size in KiB the program must fit in (default 256)")


def _outputs(args) -> list[tuple[str, str]]:
    outs = [(flag, path) for flag, path in (("-o", args.output), ("--bin", args.bin),
                                            ("--hex", args.hex), ("--listing", args.listing))
            if path is not None]
    if not outs:
        raise UserError("no output requested: give -o OUT (ELF), --bin, --hex or --listing")
    inputs = {os.path.realpath(s) for s in args.sources if s != "-"}
    seen = {}
    for flag, path in outs:
        if path == "-":
            continue
        real = os.path.realpath(path)
        if real in inputs:
            raise UserError(f"{flag} {path}: refusing to overwrite an input file")
        if real in seen:
            raise UserError(f"{flag} {path}: same file as {seen[real]}")
        seen[real] = flag
    return outs


def _read_sources(names: list[str]) -> list[tuple[str, str]]:
    sources = []
    for name in names:
        try:
            text = sys.stdin.read() if name == "-" else Path(name).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise UserError(f"cannot read {name}: {exc}")
        sources.append(("<stdin>" if name == "-" else name, text))
    return sources


def run(args) -> int:
    from spikekal.asm import AsmError, assemble
    from spikekal.asm import output
    from spikekal.elf import write_elf

    if args.ram_size <= 0:
        raise UserError(f"--ram-size {args.ram_size}: must be a positive number of KiB")
    outs = _outputs(args)
    try:
        program = assemble(_read_sources(args.sources), text_base=_address(args.text_base),
                           ram_size=args.ram_size * 1024)
    except AsmError as exc:
        for diag in exc.diagnostics:
            print(diag, file=sys.stderr)
        return 1
    for diag in program.warnings:
        print(diag, file=sys.stderr)
    writers = {
        "-o": lambda path: write_elf(path, program.entry, program.sections, program.symbols),
        "--bin": lambda path: Path(path).write_bytes(output.raw_binary(program)),
        "--hex": lambda path: Path(path).write_text(output.readmemh(program)),
        "--listing": lambda path: (sys.stdout.write(output.listing(program)) if path == "-"
                                   else Path(path).write_text(output.listing(program))),
    }
    for flag, path in outs:
        try:
            writers[flag](path)
        except OSError as exc:
            raise UserError(f"{flag} {path}: cannot write: {exc.strerror}")
    return 0
