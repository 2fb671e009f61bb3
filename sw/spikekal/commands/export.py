"""``spikekal export {nfu,core,soc} -o FILE.v``: the gateware as synthesisable Verilog, for
a user's own HDL flow (``spikekal.api.export_verilog``; the ports are in docs/hardware.md)."""
from __future__ import annotations

from spikekal.commands.options import add_lanes_argument
from spikekal.errors import UserError

HELP = "write the NFU, the core or the SoC as synthesisable Verilog"
DESIGNS = ("nfu", "core", "soc")


def add_arguments(parser) -> None:
    parser.add_argument("design", choices=DESIGNS,
                        help="nfu: the neuromorphic unit; core: the RV32IM core with its NFU "
                             "port; soc: core, NFU, RAM and host device")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.v",
                        help="the Verilog file to write ('-' for standard output)")
    add_lanes_argument(parser, 1, "NFU LANES (nfu, soc; default 1)")
    parser.add_argument("--ram-size", default=None, metavar="SIZE",
                        help="RAM size at 0x80000000 (core: its memory map; soc: its RAM): "
                             "bytes, 0x hex, or K/M/G (default 256K)")
    parser.add_argument("--no-nfu", action="store_true",
                        help="core or soc without the NFU (its instructions are illegal)")
    parser.add_argument("--program", metavar="ELF",
                        help="soc: the RAM starts with this program, reset_pc at its entry")


def run_command(args) -> int:
    from spikekal.api import export_verilog
    from spikekal.files import Outputs
    from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE, parse_ram_size

    from spikekal.hw.export import MAX_SOC_RAM

    if args.design == "nfu" and (args.no_nfu or args.ram_size or args.program):
        raise UserError("--no-nfu, --ram-size and --program apply to core and soc, not nfu")
    if args.program and args.design != "soc":
        raise UserError("--program applies to soc only")
    ram_size = parse_ram_size(args.ram_size) if args.ram_size else DEFAULT_RAM_SIZE
    if args.design == "soc" and ram_size > MAX_SOC_RAM:
        raise UserError(f"--ram-size {args.ram_size}: at most {MAX_SOC_RAM // 1024}K for an "
                        "exported SoC (its RAM's contents are written into the Verilog)")
    inputs = [args.program] if args.program else []
    with Outputs(inputs=inputs) as outputs:
        out = outputs.add("-o", args.output, "w")
        program = None
        if args.program:
            from spikekal.toolchain.elf import load_image
            program = load_image(args.program, RAM_BASE, ram_size)
        text, ports = export_verilog(args.design, lanes=args.lanes, ram_size=ram_size,
                                     nfu=not args.no_nfu, program=program)
        out.file.write(text)
    if args.output != "-":
        print(f"wrote {args.output}: module spikekal_{args.design}, {len(ports)} ports "
              "(docs/hardware.md)")
    return 0
