"""``spikekal synth {nfu,core,soc}``: place and route for fmax, the critical path and the
resources (``spikekal.api.designs.place_and_route``), or (``--target``) Yosys cell counts
(``spikekal.api.designs.cell_counts``).

Place and route wraps each design so every path is register to register, synthesises
it once and runs nextpnr with each of ``--seeds`` seeds on ``--device`` (ECP5-25F
unless given); it prints a table (the design's LUT4s, flip-flops, DSPs, block RAMs,
the device's utilisation, the best fmax with the spread over the seeds, the critical
path's start and end as source names), writes it and its JSON (``-o FILE``: FILE and
FILE.json), and records each result in the user cache for ``spikekal run`` and
``bench run``.
"""
from __future__ import annotations

import json
import sys

from spikekal.errors import UserError

HELP = ("place and route the NFU, the core or the SoC (fmax, critical path, LUTs, flip-flops, "
        "DSPs, block RAMs), or count cells with Yosys (--target)")

HEADER = ("| design          | LANES | target |   LUTs |   FFs | BRAMs | DSPs | LUTRAM | carry |\n"
          "|:----------------|------:|:-------|-------:|------:|------:|-----:|-------:|------:|")


def add_arguments(parser) -> None:
    from spikekal.api.designs import NFU_KINDS, SEEDS_MAX, UNITS
    from spikekal.hw.devices import DEVICES
    from spikekal.hw.synth import TARGETS
    from spikekal.nfu.config import LANES

    parser.add_argument("unit", choices=UNITS,
                        help="nfu: the neuromorphic unit; core: the core alone and with the "
                             "NFU attached; soc: core, NFU, RAM and host device")
    parser.add_argument("--lanes", type=int, action="append", choices=LANES,
                        help="LANES setting (repeatable; default 1, and 1, 2, 4 and 8 for the "
                             "NFU's cell counts)")
    parser.add_argument("--device", action="append", choices=sorted(DEVICES),
                        help="place and route on this part (repeatable; default ecp5-25k: "
                             "LFE5U-25F, CABGA381, speed 6; up5k: iCE40UP5K, SG48)")
    parser.add_argument("--seeds", type=int, default=3,
                        help=f"place-and-route seeds 1..N (1-{SEEDS_MAX}, default 3): the best "
                             "fmax is reported with the spread")
    parser.add_argument("--nfu", choices=NFU_KINDS, default="spikekal",
                        help="spikekal: the unit Spike-Kal runs on, the registers its network "
                             "never changes fixed at elaboration (default); shifts: only its "
                             "shifts fixed; general: every register writable; linear, "
                             "lorenz, uav: the unit for that scenario's network alone, its "
                             "layer descriptors fixed too")
    parser.add_argument("--ram-size", metavar="BYTES",
                        help="soc: the RAM (default 64K on ECP5, 4K on iCE40)")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the place-and-route report to FILE and its JSON to FILE.json")
    parser.add_argument("--target", action="append", choices=sorted(TARGETS),
                        help="Yosys cell counts only, for this family (repeatable), without "
                             "place and route")
    parser.add_argument("--share", action="store_true",
                        help="cell counts: run the family's synth script unchanged, with its "
                             "share pass (slow: over an hour for the NFU at LANES 8)")


def _say(text: str) -> None:
    print(f"synth: {text}", file=sys.stderr, flush=True)


def format_row(row) -> str:
    """One line of the cell-count table (a ``spikekal.api.designs.CellCount``)."""
    r = row.resources
    lanes_text = "-" if row.lanes is None else str(row.lanes)
    return (f"| {row.design:15s} | {lanes_text:>5s} | {row.target:6s} | {r.luts:6d} | "
            f"{r.ffs:5d} | {r.brams:5g} | {r.dsps:4d} | {r.lutram:6d} | {r.carry:5d} |")


def _cell_counts(args) -> int:
    from spikekal.api.designs import cell_counts

    if args.device or args.output or args.ram_size:
        raise UserError("--device, --ram-size and -o are for place and route, not the cell "
                        "counts of --target")
    print(HEADER)
    for row in cell_counts(args.unit, lanes=args.lanes, targets=args.target, kind=args.nfu,
                           share=args.share, progress=_say):
        print(format_row(row), flush=True)
        _say(f"{row.seconds:.0f} s")
    return 0


def run_command(args) -> int:
    if args.target:
        return _cell_counts(args)
    from spikekal.api.designs import place_and_route
    from spikekal.files import Outputs
    from spikekal.hw import timing_report
    from spikekal.machine.memory_map import parse_ram_size

    if args.share:
        raise UserError("--share is for the cell counts of --target")
    if args.output == "-":
        raise UserError("-o -: the report is printed anyway; -o names the file to write it "
                        "to (and FILE.json beside it)")
    ram_size = parse_ram_size(args.ram_size) if args.ram_size else None
    with Outputs() as outputs:
        text_out = outputs.add("-o", args.output, "w") if args.output else None
        json_out = outputs.add("-o", args.output + ".json", "w") if args.output else None
        reports = place_and_route(args.unit, lanes=args.lanes,
                                  devices=args.device or ["ecp5-25k"], seeds=args.seeds,
                                  kind=args.nfu, ram_size=ram_size, progress=_say)
        text = timing_report.render(reports)
        print(text)
        if text_out is not None and json_out is not None:
            text_out.file.write(text + "\n")
            json_out.file.write(json.dumps([r.to_json() for r in reports], indent=2) + "\n")
    return 0
