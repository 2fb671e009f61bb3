"""``spikekal compare TRACE_A TRACE_B``: two commit traces, instruction by instruction.

Either trace may be Spike text or ``.npz`` (``spikekal.machine.trace.read_trace``). Every row
field in ``spikekal.machine.trace.COMPARED_FIELDS`` must agree, ``cycle`` too when both traces
carry cycles (``.npz``), and so must the outcome and host trace when both carry them.
Exit status 0 when they agree; otherwise 1 and the first divergence: instruction
index, pc, field, both values, and the rows before it.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

HELP = "compare two commit traces (text or .npz) and report the first divergence"
HEX_FIELDS = ("pc", "insn", "rd_value", "mem_addr", "mem_data")


@dataclass(frozen=True)
class Divergence:
    """Where two traces first differ: row ``index`` (or the outcome), field, both values."""

    index: int
    field: str
    a: object
    b: object


def add_arguments(parser) -> None:
    parser.add_argument("trace_a", help="commit trace (Spike text or .npz)")
    parser.add_argument("trace_b", help="commit trace to compare it with")
    parser.add_argument("--context", type=int, default=3, metavar="N",
                        help="rows shown before the divergence (default 3)")


def first_divergence(a, b) -> Divergence | None:
    """The first difference between two ``Trace`` objects, or None when they agree."""
    import numpy as np

    from spikekal.machine.trace import COMPARED_FIELDS

    fields = list(COMPARED_FIELDS) + (["cycle"] if a.has_cycles and b.has_cycles else [])
    n = min(len(a.records), len(b.records))
    ra, rb = a.records[:n], b.records[:n]
    differs = np.zeros(n, dtype=bool)
    for name in fields:
        differs |= ra[name] != rb[name]
    if differs.any():
        index = int(np.flatnonzero(differs)[0])
        name = next(f for f in fields if ra[f][index] != rb[f][index])
        return Divergence(index, name, int(ra[name][index]), int(rb[name][index]))
    if len(a.records) != len(b.records):
        return Divergence(n, "length", len(a.records), len(b.records))
    if a.outcome is not None and b.outcome is not None:
        for key in sorted(set(a.outcome) | set(b.outcome)):
            if a.outcome.get(key) != b.outcome.get(key):
                return Divergence(n, f"outcome.{key}", a.outcome.get(key), b.outcome.get(key))
    if a.host_trace is not None and b.host_trace is not None:
        words_a, words_b = [int(w) for w in a.host_trace], [int(w) for w in b.host_trace]
        if words_a != words_b:
            return Divergence(n, "host_trace", words_a, words_b)
    return None


def _value(field: str, value) -> str:
    if field in HEX_FIELDS and isinstance(value, int):
        return f"0x{value:08x}"
    return str(value)


def report(a, b, d: Divergence, names: tuple[str, str], context: int) -> str:
    """The divergence message: position, field and values, then the rows around it."""
    from spikekal.machine.trace import format_row

    lines = []
    if d.field == "length" or d.field.startswith(("outcome", "host_trace")):
        lines.append(f"traces agree on {d.index} instructions, then differ in {d.field}: "
                     f"{names[0]} {_value(d.field, d.a)}, {names[1]} {_value(d.field, d.b)}")
    else:
        pc = int(a.records["pc"][d.index])
        lines.append(f"traces differ at instruction {d.index} (pc 0x{pc:08x}), field "
                     f"{d.field}: {names[0]} {_value(d.field, d.a)}, "
                     f"{names[1]} {_value(d.field, d.b)}")
    for index in range(max(0, d.index - context), d.index):
        lines.append(f"  {index:8d}   {format_row(tuple(a.records[index]))}")
    for label, trace in zip("AB", (a, b), strict=True):
        if d.index < len(trace.records):
            lines.append(f"  {d.index:8d} {label} {format_row(tuple(trace.records[d.index]))}")
    return "\n".join(lines)


def run(args) -> int:
    from spikekal.errors import UserError
    from spikekal.machine.trace import read_trace

    if args.context < 0:
        raise UserError(f"--context {args.context}: must be 0 or more")
    a, b = read_trace(args.trace_a), read_trace(args.trace_b)
    d = first_divergence(a, b)
    if d is None:
        print(f"traces agree: {len(a.records)} instructions")
        return 0
    print(report(a, b, d, (args.trace_a, args.trace_b), args.context), file=sys.stderr)
    return 1
