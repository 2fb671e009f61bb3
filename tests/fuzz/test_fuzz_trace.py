"""Fuzzing the trace reader and ``spikekal compare`` with mutated text and ``.npz`` traces:
each is read back into records or refused with a ``UserError``; compare exits 0, 1 or
2 with no traceback. Mutations include digits that are not ASCII (``x1²``, ``nfu ²``),
digit separators, odd separators and over-long lines, and archives whose parts claim
sizes far past what they hold (a decompression bomb's headers)."""
import io
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

from spikekal.engines.compare import compare_traces, report
from spikekal.errors import UserError
from spikekal.engines.iss.builder import Builder, execute
from spikekal.machine.memory_map import HOST_BASE, RAM_BASE
from spikekal.machine.trace import TRACE_DTYPE, Trace, TraceWriter, format_row, read_trace
from tests.support.fuzzing import assert_documented_end, budgets, cli, run_property


def _rows():
    b = Builder().li("x5", RAM_BASE + 0x800).li("x6", 0x1234_5678).li("x7", HOST_BASE)
    b.op("sw", rs1="x5", rs2="x6").op("lw", "x8", "x5").op("sb", rs1="x7", rs2="x6")
    b.op("lbu", "x9", "x5", imm=1).op("sh", rs1="x5", rs2="x6", imm=2)
    rows = []

    class Sink:
        append = rows.append
    _, outcome = execute(b.exit("zero"), trace=Sink)
    return rows, outcome


ROWS, OUTCOME = _rows()
LINES = [format_row(row) for row in ROWS]


def _reference() -> tuple[bytes, Trace]:
    """The ``.npz`` trace of the run, as bytes and as read back."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "ref.npz")
        writer = TraceWriter(npz=path)
        for row in ROWS:
            writer.append(row)
        writer.close(OUTCOME, [])
        return path.read_bytes(), read_trace(path)


REFERENCE, REFERENCE_TRACE = _reference()
TOKENS = ["core", "0:", "3", "0x80000000", "(0x00000013)", "x5", "x0", "x99", "mem", "nfu",
          "12", "0xzz", "0x" + "f" * 9, "0x1234", "0x123", "(0x", "", "\t", "\udcff", "é",
          "x1\u00b2", "\u00b2", "\u0661", "0x8000_0000", "1_2", "\x0c", "\u2028", "\x1c",
          "\r", "0x" + "0" * 2000]


def _npz_bytes(records=None, outcome="", host=(), **extra) -> bytes:
    out = io.BytesIO()
    parts: dict[str, Any] = dict(
        records=np.array(ROWS, dtype=TRACE_DTYPE) if records is None else records,
        outcome=np.array(outcome), host_trace=np.array(host, dtype="<u4"))
    parts.update(extra)
    np.savez_compressed(out, **parts)
    return out.getvalue()


@st.composite
def text_trace(draw):
    lines = list(LINES)
    for _ in range(draw(st.integers(0, 4))):
        at = draw(st.integers(0, len(lines) - 1))
        words = lines[at].split()
        kind = draw(st.sampled_from(["token", "drop", "append", "line", "swap"]))
        if kind == "token" and words:
            words[draw(st.integers(0, len(words) - 1))] = draw(st.sampled_from(TOKENS))
        elif kind == "drop" and len(words) > 1:
            del words[draw(st.integers(0, len(words) - 1))]
        elif kind == "append":
            words.append(draw(st.sampled_from(TOKENS)))
        elif kind == "line":
            words = draw(st.lists(st.sampled_from(TOKENS), max_size=8))
        else:
            lines.insert(draw(st.integers(0, len(lines))), lines.pop(at))
        lines[at] = " ".join(words)
    return "\n".join(lines).encode("utf-8", "surrogateescape")


@st.composite
def npz_trace(draw):
    kind = draw(st.sampled_from(["bytes", "records", "outcome", "host", "extra", "claims"]))
    if kind == "bytes":                           # a damaged archive
        data = bytearray(_npz_bytes(outcome='{"reason": "exit"}'))
        for _ in range(draw(st.integers(1, 4))):
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        return bytes(data[:draw(st.integers(0, len(data)))])
    if kind == "records":
        dtype = draw(st.sampled_from([TRACE_DTYPE, "<u4", "f8", [("pc", "<u4")], "O"]))
        shape = draw(st.sampled_from([(0,), (3,), (2, 2)]))
        try:
            return _npz_bytes(records=np.zeros(shape, dtype=dtype))
        except ValueError:                        # numpy will not save object arrays: fine
            return _npz_bytes()
    if kind == "outcome":
        return _npz_bytes(outcome=draw(st.sampled_from(["[]", "{", "1", "null", '{"a": 1}',
                                                        "\"x\""])))
    if kind == "host":
        return _npz_bytes(host_trace=np.zeros((2, 2), dtype="<u4"))
    if kind == "claims":                          # a part's header claims far more data
        return _claiming(draw(st.sampled_from(["records", "outcome", "host_trace"])),
                         draw(st.sampled_from([1 << 20, 1 << 30, 1 << 40])))
    return _npz_bytes(extra=np.arange(3))


def _claiming(part: str, count: int) -> bytes:
    """A trace .npz whose ``part`` claims ``count`` elements (the data cut short)."""
    import zipfile

    descr = {"records": np.lib.format.dtype_to_descr(TRACE_DTYPE), "outcome": f"<U{count}",
             "host_trace": "<u4"}
    shapes = {"records": (count,), "outcome": (), "host_trace": (count,)}
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(_npz_bytes())) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == f"{part}.npy":
                header = io.BytesIO()
                np.lib.format.write_array_header_1_0(header, {
                    "descr": descr[part], "fortran_order": False, "shape": shapes[part]})
                data = header.getvalue() + bytes(32)
            dst.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return out.getvalue()


def read_or_refuse(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "t.trace")
        path.write_bytes(data)
        reference = Path(tmp, "ref.npz")
        reference.write_bytes(REFERENCE)
        try:
            trace = read_trace(path)
        except UserError as exc:
            assert str(exc).startswith(str(path))
        else:
            assert trace.records.dtype == TRACE_DTYPE and trace.records.ndim == 1
            d = compare_traces(REFERENCE_TRACE, trace)
            if d is not None:
                report(REFERENCE_TRACE, trace, d, ("a", "b"), 3)
        status, _, err = cli(["compare", reference, path])
        assert_documented_end("compare", status, err, (0, 1, 2))


@budgets(slow=3000, default=150)
def test_mutated_traces_are_read_or_refused(examples):
    run_property("trace-mutated", examples, st.one_of(text_trace(), npz_trace()),
                 read_or_refuse)
