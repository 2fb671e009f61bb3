"""``spikekal compile SCENARIO -o fw.elf [-S fw.s]`` (or ``--model FILE``): Spike-Kal (or
its teacher alone) as firmware for the machine, the observations linked in as a table
(``spikekal.api.compile_filter``)."""
from __future__ import annotations

import sys

from spikekal.commands.options import (add_data_arguments, add_lanes_argument, ram_size_from,
                                       scenario_from)
from spikekal.models.fixedpoint.kernels import VARIANTS

HELP = "compile Spike-Kal for a scenario to RV32IM + Xnfu firmware (ELF, assembly)"


def add_arguments(parser) -> None:
    add_data_arguments(parser)
    add_lanes_argument(parser, None, "NFU LANES the firmware is meant for (the image is the same "
                                     "for every LANES; only the run's cycles change)")
    parser.add_argument("--no-nfu", action="store_true",
                        help="compute the network with plain RV32IM instructions (same results)")
    parser.add_argument("--variant", choices=VARIANTS, default="spikekal",
                        help="spikekal (default) or kf: the teacher KF/EKF alone, the baseline "
                             "of cost")
    parser.add_argument("-o", "--output", metavar="FW.elf", required=True, help="ELF to write")
    parser.add_argument("-S", dest="assembly", metavar="FW.s", help="also write the assembly")


def run_command(args) -> int:
    from spikekal.api import compile_filter
    from spikekal.files import Outputs
    from spikekal.toolchain.elf import elf_bytes

    ins = [p for p in (args.obs, args.model) if p]
    with Outputs(inputs=ins) as outputs:
        elf = outputs.add("-o", args.output, "wb")
        asm = outputs.add("-S", args.assembly, "w") if args.assembly else None
        scenario, what = scenario_from(args)
        build = compile_filter(scenario, steps=args.steps, no_nfu=args.no_nfu,
                               variant=args.variant, ram_size=ram_size_from(args))
        linked = build.linked
        elf.file.write(elf_bytes(linked.entry, linked.sections, linked.symbols))
        if asm is not None:
            asm.file.write(build.source)
    sizes = build.sizes()
    print(f"{args.output}: {args.variant} for {what}, {build.program.steps} steps"
          f"{', network in software' if args.no_nfu else ''}; code {sizes['text']} bytes, "
          f"data {sizes['data']} bytes, for a {build.ram_size // 1024} KiB RAM", file=sys.stdout)
    return 0
