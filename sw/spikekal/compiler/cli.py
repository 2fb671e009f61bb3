"""``spikekal compile SCENARIO -o fw.elf [-S fw.s]``: Spike-Kal (or its teacher alone) as
firmware for the machine, the observations linked in as a table."""
from __future__ import annotations

import sys

from spikekal.errors import UserError

HELP = "compile Spike-Kal for a scenario to RV32IM + Xnfu firmware (ELF, assembly)"


def add_arguments(parser) -> None:
    from spikekal.compiler import inputs

    inputs.add_arguments(parser)
    parser.add_argument("--lanes", type=int, choices=(1, 2, 4, 8),
                        help="NFU LANES the firmware is meant for (the image is the same for every "
                             "LANES; only the run's cycles change)")
    parser.add_argument("--no-nfu", action="store_true",
                        help="compute the network with plain RV32IM instructions (same results)")
    parser.add_argument("--variant", choices=("spikekal", "kf"), default="spikekal",
                        help="spikekal (default) or kf: the teacher KF/EKF alone, the baseline "
                             "of cost")
    parser.add_argument("-o", "--output", metavar="FW.elf", required=True, help="ELF to write")
    parser.add_argument("-S", dest="assembly", metavar="FW.s", help="also write the assembly")


def compile_firmware(scenario, *, steps=None, no_nfu=False, variant="spikekal", cfg=None,
                     ram_size=None):
    """(Firmware, NetworkConfig): the notebook form of ``spikekal compile``."""
    from spikekal.asm import AsmError
    from spikekal.compiler.firmware import compile_program
    from spikekal.filters.spikekal import config_for
    from spikekal.fixedpoint import kernels
    from spikekal.memory_map import DEFAULT_RAM_SIZE
    from spikekal.nfu.config import NFUConfig

    try:
        cfg = cfg or config_for(scenario)
        program = kernels.build(scenario, cfg, NFUConfig(), variant, steps)
    except ValueError as exc:
        raise UserError(f"this scenario does not fit the fixed-point formats: {exc}") from None
    ram = ram_size or DEFAULT_RAM_SIZE
    try:
        firmware = compile_program(program, no_nfu=no_nfu, ram_size=ram)
    except AsmError as exc:
        if any("RAM" in d.message for d in exc.diagnostics):
            raise UserError(_too_big(program, no_nfu, ram)) from None
        first = str(exc.diagnostics[0]) if exc.diagnostics else str(exc)
        raise UserError(f"the firmware does not build: {first}") from None
    return firmware, cfg


def _too_big(program, no_nfu: bool, ram: int) -> str:
    """What a firmware past the RAM needs: the program linked with one observation row
    and no RAM limit, plus the other rows of the table (assembling them all would take
    as long again)."""
    import dataclasses

    from spikekal.compiler.firmware import compile_program

    one = dataclasses.replace(program, obs=program.obs[:1], steps=1)
    sizes = compile_program(one, no_nfu=no_nfu, ram_size=1 << 30).sizes()
    row = 4 * (len(next((r for r in program.obs if r is not None), [])) + 1)
    table = row * len(program.obs)
    total = sum(sizes.values()) + table - row
    return (f"the firmware does not fit the {ram}-byte RAM: it needs about {total} bytes "
            f"(code {sizes['text']}, the observation table {table} for {program.steps} "
            f"steps); use fewer steps (--steps)")


def run(args) -> int:
    from spikekal.compiler import inputs
    from spikekal.elf import elf_bytes
    from spikekal.files import Outputs

    ins = [args.obs] if args.obs else []
    with Outputs(inputs=ins) as outputs:
        elf = outputs.add("-o", args.output, "wb")
        asm = outputs.add("-S", args.assembly, "w") if args.assembly else None
        scenario, what = inputs.scenario_from(args)
        firmware, _ = compile_firmware(scenario, steps=args.steps, no_nfu=args.no_nfu,
                                       variant=args.variant)
        linked = firmware.linked
        elf.file.write(elf_bytes(linked.entry, linked.sections, linked.symbols))
        if asm is not None:
            asm.file.write(firmware.source)
    sizes = firmware.sizes()
    print(f"{args.output}: {args.variant} for {what}, {firmware.program.steps} steps"
          f"{', network in software' if args.no_nfu else ''}; code {sizes['text']} bytes, "
          f"data {sizes['data']} bytes", file=sys.stdout)
    return 0
