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
from pathlib import Path

import numpy as np

from spikekal.errors import UserError
from spikekal.isa.table import decode

ROW_FIELDS = ("pc", "insn", "rd", "rd_value", "mem", "mem_addr", "mem_size", "mem_data",
              "nfu", "nfu_latency", "cycle")
TRACE_DTYPE = np.dtype([
    ("pc", "<u4"), ("insn", "<u4"),
    ("rd", "u1"), ("rd_value", "<u4"),            # rd = 0: no register write
    ("mem", "u1"),                                # 0 none, 1 load, 2 store
    ("mem_addr", "<u4"), ("mem_size", "u1"), ("mem_data", "<u4"),
    ("nfu", "u1"), ("nfu_latency", "<u4"),        # nfu = 1 on NFU instructions
    ("cycle", "<u8"),                             # cycles before it (npz only)
])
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
    """Collects commit rows (``append``) into a text file and/or an ``.npz`` file.

    Text lines are written as rows arrive; rows for the array are packed into NumPy
    chunks so long traces stay compact. ``close(outcome, host_trace)`` finishes both.
    """

    def __init__(self, text_path=None, npz_path=None):
        self.text = _create(text_path, "w") if text_path is not None else None
        self.npz = _create(npz_path, "wb") if npz_path is not None else None
        self.npz_path = npz_path
        self.rows: list[tuple] = []
        self.chunks: list[np.ndarray] = []

    def append(self, row) -> None:
        if self.text is not None:
            self.text.write(format_row(row) + "\n")
        if self.npz is not None:
            self.rows.append(row)
            if len(self.rows) >= _CHUNK:
                self._pack()

    def extend(self, records: np.ndarray, text: str) -> None:
        """Append many rows at once: ``records`` (``TRACE_DTYPE``) and their text lines
        (``format_row`` of each, newline-terminated), from an engine that made both."""
        if self.text is not None:
            self.text.write(text)
        if self.npz is not None:
            if self.rows:
                self._pack()
            self.chunks.append(records)

    def _pack(self) -> None:
        self.chunks.append(np.array(self.rows, dtype=TRACE_DTYPE))
        self.rows = []

    def records(self) -> np.ndarray:
        """Every row appended so far as one structured array (npz output only)."""
        self._pack()
        return np.concatenate(self.chunks)

    def close(self, outcome=None, host_trace=()) -> None:
        if self.text is not None:
            self.text.close()
        if self.npz is not None:
            meta = json.dumps(asdict(outcome)) if outcome is not None else ""
            with self.npz:
                np.savez_compressed(self.npz, records=self.records(), outcome=np.array(meta),
                                    host_trace=np.array(host_trace, dtype="<u4"))


def _create(path, mode):
    """Open a trace file for writing, as a ``UserError`` when that is impossible."""
    try:
        return open(path, mode)
    except OSError as exc:
        raise UserError(f"{path}: cannot write trace: {exc.strerror}") from None


@dataclass
class Trace:
    """A commit trace read back: the records, and (from ``.npz``) the run's outcome."""

    records: np.ndarray
    outcome: dict | None = None
    host_trace: np.ndarray | None = None
    has_cycles: bool = False


def _hex(token: str, path, number: int) -> int:
    try:
        return int(token, 16)
    except ValueError:
        raise UserError(f"{path}:{number}: expected a hex value, found {token!r}") from None


def parse_line(line: str, path="<trace>", number: int = 0) -> tuple:
    """One Spike commit line back to a row tuple (``cycle`` 0, load size from the insn)."""
    tokens = line.split()
    if len(tokens) < 5 or tokens[0] != "core" or not tokens[4].startswith("(0x"):
        raise UserError(f"{path}:{number}: not a commit line: {line.strip()!r}")
    pc = _hex(tokens[3], path, number)
    insn = _hex(tokens[4].strip("()"), path, number)
    rd = rd_value = mem = addr = size = data = nfu = latency = 0
    rest = tokens[5:]
    k = 0
    while k < len(rest):
        token = rest[k]
        if token.startswith("x") and token[1:].isdigit() and k + 1 < len(rest):
            rd, rd_value, k = int(token[1:]), _hex(rest[k + 1], path, number), k + 2
        elif token == "mem" and k + 1 < len(rest):
            addr = _hex(rest[k + 1], path, number)
            if k + 2 < len(rest) and rest[k + 2].startswith("0x"):
                mem, data, size = MEM_STORE, _hex(rest[k + 2], path, number), (len(rest[k + 2]) - 2) // 2
                k += 3
            else:
                instr = decode(insn)
                mem, size, k = MEM_LOAD, _LOAD_SIZES.get(instr.name if instr else "", 0), k + 2
        elif token == "nfu" and k + 1 < len(rest) and rest[k + 1].isdigit():
            nfu, latency, k = 1, int(rest[k + 1]), k + 2
        else:
            raise UserError(f"{path}:{number}: unexpected field {token!r} in commit line")
    return (pc, insn, rd, rd_value, mem, addr, size, data, nfu, latency, 0)


def read_trace(path) -> Trace:
    """Read a trace written by ``TraceWriter``: ``.npz`` (by content) or Spike text."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read trace: {exc.strerror}") from None
    if raw[:2] == b"PK":
        with np.load(path) as data:
            meta = str(data["outcome"])
            return Trace(data["records"], json.loads(meta) if meta else None,
                         data["host_trace"], has_cycles=True)
    rows = [parse_line(line, path, n) for n, line in enumerate(raw.decode().splitlines(), 1)
            if line.strip()]
    return Trace(np.array(rows, dtype=TRACE_DTYPE))
