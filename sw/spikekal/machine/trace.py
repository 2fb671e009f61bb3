"""Commit traces: one record per retired instruction, as Spike text and as a NumPy array.

The text form is Spike's ``--log-commits`` line (``core   0: 3 PC (INSN)``, then the
register write ``xN VALUE``, then ``mem ADDR`` for a load or ``mem ADDR DATA`` for a
store) plus our ``nfu LATENCY`` field on NFU instructions. The structured form
(``TRACE_DTYPE``, saved as ``.npz`` with the outcome) carries the same fields plus the
timing model's ``cycle``. Every engine writes both with ``TraceWriter``; ``read_trace``
reads either back (``spikekal compare`` builds on it). Format: docs/iss.md.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import NamedTuple
import numpy as np

from spikekal.errors import UserError
from spikekal.isa.table import decode



class CommitRow(NamedTuple):
    """One commit-trace row with its fields by name (``cycle`` None where a row has none:
    a text trace)."""

    pc: int
    insn: int
    rd: int                          # 0: no register write
    rd_value: int
    mem: int                         # MEM_NONE, MEM_LOAD or MEM_STORE
    mem_addr: int
    mem_size: int
    mem_data: int
    nfu: int                         # 1 on NFU instructions
    nfu_latency: int
    cycle: int | None = None         # cycles before it


ROW_FIELDS = CommitRow._fields
TRACE_DTYPE = np.dtype([
    ("pc", "<u4"), ("insn", "<u4"),
    ("rd", "u1"), ("rd_value", "<u4"),            # rd = 0: no register write
    ("mem", "u1"),                                # 0 none, 1 load, 2 store
    ("mem_addr", "<u4"), ("mem_size", "u1"), ("mem_data", "<u4"),
    ("nfu", "u1"), ("nfu_latency", "<u4"),        # nfu = 1 on NFU instructions
    ("cycle", "<u8"),                             # cycles before it (npz only)
])
def row_fields(row) -> CommitRow:
    """A row tuple in ``ROW_FIELDS`` order, with its fields by name."""
    return CommitRow(*row)


# What two engines must agree on; ``cycle`` is compared only when both carry it.
COMPARED_FIELDS = ROW_FIELDS[:-1]
MEM_NONE, MEM_LOAD, MEM_STORE = 0, 1, 2
_CHUNK = 1 << 16
_LOAD_SIZES = {"lb": 1, "lbu": 1, "lh": 2, "lhu": 2, "lw": 4}


def format_row(row) -> str:
    """The Spike ``--log-commits`` line of one record (a tuple in ROW_FIELDS order)."""
    pc, insn, rd, rd_value, mem, addr, size, data, nfu, latency = row[:10]
    line = f"core   0: 3 0x{pc:08x} (0x{insn:08x})"
    if rd:
        line += f" x{rd:<2d} 0x{rd_value:08x}"
    if mem == MEM_LOAD:
        line += f" mem 0x{addr:08x}"
    elif mem == MEM_STORE:
        line += f" mem 0x{addr:08x} 0x{data:0{2 * size}x}"
    if nfu:
        line += f" nfu {latency}"
    return line


class TraceWriter:
    """Collects commit rows (``append``, or ``extend`` with many) into a text file and/or
    an ``.npz`` file.

    ``text``/``npz`` are open files (``spikekal.files.Outputs`` gives them) or paths,
    written through an ``Outputs`` of the writer's own, so they appear whole at
    ``close`` or not at all. Rows are packed into NumPy chunks, each written to both
    forms before it counts as done; ``close`` keeps the done rows only (cutting the
    text back to them), so both forms hold the same records also when a run is
    interrupted in the middle of a chunk. ``close(outcome, host_trace)`` finishes both.
    """

    def __init__(self, text=None, npz=None):
        from spikekal.files import Outputs

        self.outputs = Outputs()
        self.text = self._file("--trace", text, "w")
        self.npz = self._file("--trace npz", npz, "wb")
        self.rows: list[tuple] = []
        self.chunks: list[np.ndarray] = []
        self.done = 0           # rows in both forms
        self.text_done = 0      # characters of text those rows take

    def _file(self, flag, where, mode):
        if where is None or hasattr(where, "write"):
            return where
        return self.outputs.add(flag, where, mode).file

    def append(self, row) -> None:
        self.rows.append(row)
        if len(self.rows) >= _CHUNK:
            self._pack()

    def extend(self, records: np.ndarray, text: str) -> None:
        """Append many rows at once: ``records`` (``TRACE_DTYPE``) and their text lines
        (``format_row`` of each, newline-terminated), from an engine that made both."""
        self._pack()
        self._write(records, text)

    def _pack(self) -> None:
        if self.rows:
            rows, self.rows = self.rows, []
            self._write(np.array(rows, dtype=TRACE_DTYPE),
                        "".join(format_row(row) + "\n" for row in rows)
                        if self.text is not None else "")

    def _write(self, records: np.ndarray, text: str) -> None:
        self.chunks.append(records)
        if self.text is not None:
            self.text.write(text)
        self.done += len(records)
        self.text_done += len(text)

    def records(self) -> np.ndarray:
        """Every row appended so far as one structured array."""
        self._pack()
        return np.concatenate(self.chunks or [np.zeros(0, dtype=TRACE_DTYPE)])[:self.done]

    def close(self, outcome=None, host_trace=()) -> None:
        """Write what is left; ``outcome`` None records a run without one (interrupted)."""
        records = self.records()
        if self.text is not None and _own_file(self.text):   # text is ASCII: chars = bytes
            self.text.flush()
            self.text.truncate(self.text_done)
        if self.npz is not None:
            meta = json.dumps(asdict(outcome)) if outcome is not None else ""
            np.savez_compressed(self.npz, records=records, outcome=np.array(meta),
                                host_trace=np.array(host_trace, dtype="<u4"))
        self.outputs.commit()


def _own_file(file) -> bool:
    """Whether ``file`` is a file of the trace's own that may be cut back: seekable, and
    not standard output (which also carries the program's console output)."""
    import os

    try:
        if not file.seekable():
            return False
        mine, stdout = os.fstat(file.fileno()), os.fstat(1)
    except (OSError, ValueError, AttributeError):
        return False
    return (mine.st_dev, mine.st_ino) != (stdout.st_dev, stdout.st_ino)


@dataclass
class Trace:
    """A commit trace read back: the records, and (from ``.npz``) the run's outcome."""

    records: np.ndarray
    outcome: dict | None = None
    host_trace: np.ndarray | None = None
    has_cycles: bool = False


def _hex(token: str, path, number: int, bits: int = 32) -> int:
    try:
        value = int(token, 16)
    except ValueError:
        raise UserError(f"{path}:{number}: expected a hex value, found {token!r}") from None
    if not 0 <= value < 1 << bits:
        raise UserError(f"{path}:{number}: {token} does not fit in {bits} bits")
    return value


def parse_line(line: str, path="<trace>", number: int = 0) -> tuple:
    """One Spike commit line back to a row tuple (``cycle`` 0, load size from the insn)."""
    tokens = line.split()
    if len(tokens) < 5 or tokens[0] != "core" or not tokens[4].startswith("(0x"):
        raise UserError(f"{path}:{number}: not a commit line: {line.strip()[:80]!r}")
    pc = _hex(tokens[3], path, number)
    insn = _hex(tokens[4].strip("()"), path, number)
    rd = rd_value = mem = addr = size = data = nfu = latency = 0
    rest = tokens[5:]
    k = 0
    while k < len(rest):
        token = rest[k]
        if token.startswith("x") and token[1:].isdigit() and k + 1 < len(rest):
            rd, rd_value, k = int(token[1:]), _hex(rest[k + 1], path, number), k + 2
            if not 0 < rd < 32:
                raise UserError(f"{path}:{number}: no register {token} (x1..x31)")
        elif token == "mem" and k + 1 < len(rest):
            addr = _hex(rest[k + 1], path, number)
            if k + 2 < len(rest) and rest[k + 2].startswith("0x"):
                digits = len(rest[k + 2]) - 2
                if digits not in (2, 4, 8):
                    raise UserError(f"{path}:{number}: store data {rest[k + 2]} should have "
                                    "2, 4 or 8 hex digits (its access size)")
                mem, data, size = MEM_STORE, _hex(rest[k + 2], path, number), digits // 2
                k += 3
            else:
                instr = decode(insn)
                mem, size, k = MEM_LOAD, _LOAD_SIZES.get(instr.name if instr else "", 0), k + 2
        elif token == "nfu" and k + 1 < len(rest) and rest[k + 1].isdigit():
            nfu, latency, k = 1, int(rest[k + 1]), k + 2
            if latency >= 1 << 32:
                raise UserError(f"{path}:{number}: NFU latency {latency} does not fit in 32 bits")
        else:
            raise UserError(f"{path}:{number}: unexpected field {token[:40]!r} in commit line")
    return (pc, insn, rd, rd_value, mem, addr, size, data, nfu, latency, 0)


# Traces are read whole; this bounds what a mistaken input (a device) can take.
TRACE_READ_LIMIT = 16 << 30


def read_trace(path) -> Trace:
    """Read a trace written by ``TraceWriter``: ``.npz`` (by content) or Spike text."""
    from spikekal.files import decode_text, read_bytes

    raw = read_bytes(path, TRACE_READ_LIMIT)
    if raw[:2] == b"PK":
        return _read_npz(path, raw)
    if raw[:4] == b"\x7fELF":
        raise UserError(f"{path}: an ELF program, not a commit trace (spikekal sim PROGRAM "
                        "--trace FILE writes one)")
    text = decode_text(str(path), raw)
    rows = [parse_line(line, path, n) for n, line in enumerate(text.splitlines(), 1)
            if line.strip()]
    return Trace(np.array(rows, dtype=TRACE_DTYPE).reshape(-1))


def _read_npz(path, raw: bytes) -> Trace:
    """An ``.npz`` trace, every part checked: a damaged file is a UserError."""
    import io
    import zipfile
    import zlib

    bad = f"{path}: not a commit-trace .npz"
    try:
        with np.load(io.BytesIO(raw)) as data:
            missing = {"records", "outcome", "host_trace"} - set(data.files)
            if missing:
                raise UserError(f"{bad} (no {', '.join(sorted(missing))})")
            records, meta, host = data["records"], data["outcome"], data["host_trace"]
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError) as exc:
        raise UserError(f"{bad} ({exc})") from None
    if records.dtype != TRACE_DTYPE or records.ndim != 1:
        raise UserError(f"{bad} (records are {records.dtype}, expected spikekal's trace rows)")
    if host.ndim != 1 or host.dtype.kind not in "ui":
        raise UserError(f"{bad} (host_trace is not a list of words)")
    try:
        outcome = json.loads(str(meta)) if str(meta) else None
    except ValueError:
        raise UserError(f"{bad} (its outcome is not JSON)") from None
    if outcome is not None and not isinstance(outcome, dict):
        raise UserError(f"{bad} (its outcome is not a JSON object)")
    return Trace(records, outcome, host, has_cycles=True)
