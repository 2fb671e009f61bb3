"""The first divergence of two commit traces, instruction by instruction.

Either trace may be Spike text or ``.npz`` (``spikekal.machine.trace.read_trace``). Every
row field in ``spikekal.machine.trace.COMPARED_FIELDS`` must agree, ``cycle`` too when
both traces carry cycles (``.npz``), and so must the outcome and host trace when both
carry them. ``compare_traces`` finds the first place they differ, ``report`` says it
with the rows before it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spikekal.machine.trace import COMPARED_FIELDS, Trace, format_row

HEX_FIELDS = ("pc", "insn", "rd_value", "mem_addr", "mem_data")


@dataclass(frozen=True)
class TraceDivergence:
    """Where two traces first differ: row ``index`` (or the outcome), field, both values."""

    index: int
    field: str
    a: object
    b: object


def compare_traces(a: Trace, b: Trace) -> TraceDivergence | None:
    """The first difference between two traces, or None when they agree."""
    fields = list(COMPARED_FIELDS) + (["cycle"] if a.has_cycles and b.has_cycles else [])
    n = min(len(a.records), len(b.records))
    ra, rb = a.records[:n], b.records[:n]
    differs = np.zeros(n, dtype=bool)
    for name in fields:
        differs |= ra[name] != rb[name]
    if differs.any():
        index = int(np.flatnonzero(differs)[0])
        name = next(f for f in fields if ra[f][index] != rb[f][index])
        return TraceDivergence(index, name, int(ra[name][index]), int(rb[name][index]))
    if len(a.records) != len(b.records):
        return TraceDivergence(n, "length", len(a.records), len(b.records))
    if a.outcome is not None and b.outcome is not None:
        for key in sorted(set(a.outcome) | set(b.outcome)):
            if a.outcome.get(key) != b.outcome.get(key):
                return TraceDivergence(n, f"outcome.{key}", a.outcome.get(key), b.outcome.get(key))
    if a.host_trace is not None and b.host_trace is not None:
        words_a, words_b = [int(w) for w in a.host_trace], [int(w) for w in b.host_trace]
        if words_a != words_b:
            return TraceDivergence(n, "host_trace", words_a, words_b)
    return None


def _value(field: str, value) -> str:
    if field in HEX_FIELDS and isinstance(value, int):
        return f"0x{value:08x}"
    return str(value)


def report(a: Trace, b: Trace, d: TraceDivergence, names: tuple[str, str], context: int) -> str:
    """The divergence message: position, field and values, then the rows around it."""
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
