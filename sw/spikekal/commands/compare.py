"""``spikekal compare TRACE_A TRACE_B``: two commit traces, instruction by instruction
(``spikekal.api.compare_files``), read chunk by chunk. Exit status 0 when they agree;
otherwise 1 and the first divergence: instruction index, pc, field, both values, and
the rows before it.
"""
from __future__ import annotations

import sys

from spikekal.errors import UserError

HELP = "compare two commit traces (text or .npz) and report the first divergence"


def add_arguments(parser) -> None:
    parser.add_argument("trace_a", help="commit trace (Spike text or .npz)")
    parser.add_argument("trace_b", help="commit trace to compare it with")
    parser.add_argument("--context", type=int, default=3, metavar="N",
                        help="rows shown before the divergence (default 3)")


def run_command(args) -> int:
    from spikekal.api import compare_files
    from spikekal.engines.compare import report

    if args.context < 0:
        raise UserError(f"--context {args.context}: must be 0 or more")
    found = compare_files(args.trace_a, args.trace_b, args.context)
    if found.divergence is None:
        print(f"traces agree: {found.instructions} instructions")
        return 0
    print(report(found.a, found.b, found.divergence, (args.trace_a, args.trace_b),
                 args.context), file=sys.stderr)
    return 1
