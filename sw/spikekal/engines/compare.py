"""The first divergence of two commit traces, instruction by instruction.

Either trace may be Spike text or ``.npz`` (``spikekal.machine.trace.TraceReader``), read
and compared chunk by chunk, so memory does not grow with their length. Every row field
in ``spikekal.machine.trace.COMPARED_FIELDS`` must agree, ``cycle`` too when both traces
carry cycles (``.npz``), and so must the outcome and host trace when both carry them.
``compare_files`` compares two trace files, ``compare_traces`` two traces in memory;
``report`` says where they differ with the rows before it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spikekal.machine.trace import (COMPARED_FIELDS, TRACE_DTYPE, Trace, TraceReader,
                                    format_row)

HEX_FIELDS = ("pc", "insn", "rd_value", "mem_addr", "mem_data")


@dataclass(frozen=True)
class TraceDivergence:
    """Where two traces first differ: row ``index`` (or the outcome), field, both values."""

    index: int
    field: str
    a: object
    b: object


def _fields(a, b) -> list[str]:
    return list(COMPARED_FIELDS) + (["cycle"] if a.has_cycles and b.has_cycles else [])


def _row_divergence(ra, rb, fields: list[str], offset: int) -> TraceDivergence | None:
    """The first of the equally long record arrays ``ra``, ``rb`` (instructions
    ``offset`` on) where a field differs."""
    differs = np.zeros(len(ra), dtype=bool)
    for name in fields:
        differs |= ra[name] != rb[name]
    if not differs.any():
        return None
    index = int(np.flatnonzero(differs)[0])
    name = next(f for f in fields if ra[f][index] != rb[f][index])
    return TraceDivergence(offset + index, name, int(ra[name][index]), int(rb[name][index]))


def _end_divergence(n: int, a, b) -> TraceDivergence | None:
    """After ``n`` agreeing instructions of traces of one length: the outcome, then the
    host trace, when both carry them."""
    if a.outcome is not None and b.outcome is not None:
        for key in sorted(set(a.outcome) | set(b.outcome)):
            if a.outcome.get(key) != b.outcome.get(key):
                return TraceDivergence(n, f"outcome.{key}", a.outcome.get(key), b.outcome.get(key))
    if a.host_trace is not None and b.host_trace is not None:
        words_a, words_b = [int(w) for w in a.host_trace], [int(w) for w in b.host_trace]
        if words_a != words_b:
            return TraceDivergence(n, "host_trace", words_a, words_b)
    return None


def compare_traces(a: Trace, b: Trace) -> TraceDivergence | None:
    """The first difference between two traces in memory, or None when they agree."""
    n = min(len(a.records), len(b.records))
    d = _row_divergence(a.records[:n], b.records[:n], _fields(a, b), 0)
    if d is not None:
        return d
    if len(a.records) != len(b.records):
        return TraceDivergence(n, "length", len(a.records), len(b.records))
    return _end_divergence(n, a, b)


@dataclass
class Comparison:
    """What ``compare_files`` found: the divergence (None: the traces agree), the
    instructions compared, and windows of both traces around the divergence (the
    ``context`` rows before it and the row at it) for ``report``."""

    divergence: TraceDivergence | None
    instructions: int
    a: object
    b: object


def compare_files(path_a, path_b, context: int = 3) -> Comparison:
    """Compare two trace files chunk by chunk (``machine.trace.TraceReader``): memory
    stays the same whatever their length, and it stops at the first divergence."""
    empty = np.zeros(0, dtype=TRACE_DTYPE)
    with TraceReader(path_a) as reader_a, TraceReader(path_b) as reader_b:
        fields = _fields(reader_a, reader_b)
        chunks_a, chunks_b = reader_a.chunks(), reader_b.chunks()
        buf_a, buf_b, done, tail = empty, empty, 0, empty
        while True:
            if not len(buf_a):
                buf_a = next(chunks_a, empty)
            if not len(buf_b):
                buf_b = next(chunks_b, empty)
            n = min(len(buf_a), len(buf_b))
            if n == 0:
                break
            d = _row_divergence(buf_a[:n], buf_b[:n], fields, done)
            if d is not None:
                k = d.index - done
                before = np.concatenate([tail, buf_a[:k]])[-context:] if context else empty
                return Comparison(d, d.index, Trace(np.concatenate([before, buf_a[k:k + 1]]),
                                                    start=d.index - len(before)),
                                  Trace(buf_b[k:k + 1], start=d.index))
            tail = np.concatenate([tail, buf_a[:n]])[-context:] if context else empty
            done, buf_a, buf_b = done + n, buf_a[n:], buf_b[n:]
        if len(buf_a) or len(buf_b):          # one is longer: count the rest of it
            rest_a = len(buf_a) + sum(len(c) for c in chunks_a)
            rest_b = len(buf_b) + sum(len(c) for c in chunks_b)
            d = TraceDivergence(done, "length", done + rest_a, done + rest_b)
            return Comparison(d, done, Trace(np.concatenate([tail, buf_a[:1]]),
                                             start=done - len(tail)),
                              Trace(buf_b[:1], start=done))
        d = _end_divergence(done, reader_a, reader_b)
        return Comparison(d, done, Trace(tail, start=done - len(tail)), Trace(empty, start=done))


def _value(field: str, value) -> str:
    if field in HEX_FIELDS and isinstance(value, int):
        return f"0x{value:08x}"
    return str(value)


def report(a, b, d: TraceDivergence, names: tuple[str, str], context: int) -> str:
    """The divergence message: position, field and values, then the rows around it."""
    lines = []
    if d.field == "length" or d.field.startswith(("outcome", "host_trace")):
        lines.append(f"traces agree on {d.index} instructions, then differ in {d.field}: "
                     f"{names[0]} {_value(d.field, d.a)}, {names[1]} {_value(d.field, d.b)}")
    else:
        pc = int(a.records["pc"][d.index - a.start])
        lines.append(f"traces differ at instruction {d.index} (pc 0x{pc:08x}), field "
                     f"{d.field}: {names[0]} {_value(d.field, d.a)}, "
                     f"{names[1]} {_value(d.field, d.b)}")
    for index in range(max(a.start, d.index - context), d.index):
        lines.append(f"  {index:8d}   {format_row(tuple(a.records[index - a.start]))}")
    for label, trace in zip("AB", (a, b), strict=True):
        if trace.start <= d.index < trace.start + len(trace.records):
            row = trace.records[d.index - trace.start]
            lines.append(f"  {d.index:8d} {label} {format_row(tuple(row))}")
    return "\n".join(lines)
