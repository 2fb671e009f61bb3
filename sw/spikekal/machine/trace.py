"""Commit traces: one record per retired instruction, as Spike text and as a NumPy array.

The text form is Spike's ``--log-commits`` line (``core   0: 3 PC (INSN)``, then the
register write ``xN VALUE``, then ``mem ADDR`` for a load or ``mem ADDR DATA`` for a
store) plus our ``nfu LATENCY`` field on NFU instructions. The structured form
(``TRACE_DTYPE``, saved as ``.npz`` with the outcome) carries the same fields plus the
timing model's ``cycle``. Every engine writes both with ``TraceWriter``; ``read_trace``
reads either back (``spikekal compare`` builds on it). Format: docs/iss.md.
"""
from __future__ import annotations

import contextlib
import json
from dataclasses import asdict, dataclass
from typing import NamedTuple
import numpy as np

from spikekal.errors import UserError
from spikekal.isa.table import decode
from spikekal.numerals import decimal_digits, to_int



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
    """A commit trace read back: the records, and (from ``.npz``) the run's outcome.
    ``records[k]`` is instruction ``start + k`` (a window of a longer trace has start > 0)."""

    records: np.ndarray
    outcome: dict | None = None
    host_trace: np.ndarray | None = None
    has_cycles: bool = False
    start: int = 0


def _hex(token: str, path, number: int, bits: int = 32) -> int:
    try:
        value = to_int(token, 16)
    except ValueError:
        raise UserError(f"{path}:{number}: expected a hex value, found {token!r}") from None
    if not 0 <= value < 1 << bits:
        raise UserError(f"{path}:{number}: {token} does not fit in {bits} bits")
    return value


def parse_line(line: str, path="<trace>", number: int = 0) -> tuple:
    """One Spike commit line back to a row tuple (``cycle`` 0, load size from the insn)."""
    tokens = [t for t in line.replace("\t", " ").split(" ") if t]   # fields: spaces, tabs
    if len(tokens) < 5 or tokens[0] != "core" or not tokens[4].startswith("(0x"):
        raise UserError(f"{path}:{number}: not a commit line: {line.strip()[:80]!r}")
    pc = _hex(tokens[3], path, number)
    insn = _hex(tokens[4].strip("()"), path, number)
    rd = rd_value = mem = addr = size = data = nfu = latency = 0
    rest = tokens[5:]
    k = 0
    while k < len(rest):
        token = rest[k]
        if token.startswith("x") and decimal_digits(token[1:]) and k + 1 < len(rest):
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
        elif token == "nfu" and k + 1 < len(rest) and decimal_digits(rest[k + 1]):
            nfu, latency, k = 1, int(rest[k + 1]), k + 2
            if latency >= 1 << 32:
                raise UserError(f"{path}:{number}: NFU latency {latency} does not fit in 32 bits")
        else:
            raise UserError(f"{path}:{number}: unexpected field {token[:40]!r} in commit line")
    return (pc, insn, rd, rd_value, mem, addr, size, data, nfu, latency, 0)


# Traces are read piece by piece (``TraceReader``): memory does not grow with a trace's
# length when it is compared, and a file that is not a trace is refused at its first
# line. A commit line is under 120 characters; a longer one is not a trace.
LINE_LIMIT = 1024
CHUNK_ROWS = 1 << 16
_BLOCK = 1 << 20
# The parts of an .npz trace besides its records, which are read whole: at most these
# many bytes once expanded (a compressed archive may claim any size: the check is made
# on each part's header before it is read).
HOST_TRACE_LIMIT = 64 << 20
OUTCOME_LIMIT = 1 << 20


class TraceReader:
    """A commit trace written by ``TraceWriter`` (``.npz`` by content, or Spike text),
    read in chunks of at most CHUNK_ROWS records: ``chunks()`` yields them as
    ``TRACE_DTYPE`` arrays. ``outcome``, ``host_trace`` and ``has_cycles`` are known
    once it is open (text has none of them). Use as a context manager; anything that
    is not a trace is a ``UserError`` naming the file (and line)."""

    def __init__(self, path):
        self.path = path
        self.outcome: dict | None = None
        self.host_trace: np.ndarray | None = None
        self.has_cycles = False
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> TraceReader:
        from spikekal.files import open_input

        self._file = self._stack.enter_context(open_input(self.path))
        head = self._peek(4)
        if head[:4] == b"\x7fELF":
            raise UserError(f"{self.path}: an ELF program, not a commit trace (spikekal sim "
                            "PROGRAM --trace FILE writes one)")
        self._zip = self._open_npz() if head[:2] == b"PK" else None
        return self

    def __exit__(self, *exc) -> None:
        self._stack.close()

    def _peek(self, n: int) -> bytes:
        """The first ``n`` bytes, without consuming them (kept for the text reader)."""
        self._head = self._read(n)
        return self._head

    def _read(self, n: int) -> bytes:
        try:
            return self._file.read(n)
        except OSError as exc:
            raise UserError(f"cannot read {self.path}: {exc.strerror or exc}") from None

    def chunks(self):
        """The records, CHUNK_ROWS at a time (the last chunk may be shorter)."""
        if self._zip is not None:
            yield from self._npz_chunks()
        else:
            yield from self._text_chunks()

    # ---- Spike text ----

    def _text_chunks(self):
        rows: list[tuple] = []
        pending, number, first = self._head, 0, True
        while True:
            block = self._read(_BLOCK)
            pending += block
            cut = pending.rfind(b"\n") + 1 if block else len(pending)
            if cut == 0 and len(pending) > LINE_LIMIT:
                cut = len(pending)           # one line too long: refused by _lines
            complete, pending = pending[:cut], pending[cut:]
            for line in self._lines(complete, number, first):
                number += 1
                if line.strip():
                    rows.append(parse_line(line, self.path, number))
                if len(rows) == CHUNK_ROWS:
                    yield np.array(rows, dtype=TRACE_DTYPE)
                    rows = []
            first = first and not complete
            if not block:
                break
        if rows:
            yield np.array(rows, dtype=TRACE_DTYPE)

    def _lines(self, data: bytes, before: int, first: bool) -> list[str]:
        """The lines of ``data``, lines ``before + 1`` on, decoded: lines end at ``\\n``
        (``\\r\\n`` too) only, a UTF-8 byte-order mark at the start of the file is
        dropped, a byte that is not UTF-8 is an error at its line and column."""
        if first and data.startswith(b"\xef\xbb\xbf"):
            data = data[3:]
        raw = data.split(b"\n")
        if data.endswith(b"\n"):
            raw.pop()
        for k, line in enumerate(raw):
            if len(line) > LINE_LIMIT:
                raise UserError(f"{self.path}:{before + k + 1}: a line of more than "
                                f"{LINE_LIMIT} bytes: not a commit trace")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            number = before + data.count(b"\n", 0, exc.start) + 1
            col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
            raise UserError(f"{self.path}:{number}:{col}: byte {data[exc.start]:#04x} is not "
                            "UTF-8 text (save the file as UTF-8)") from None
        return [text_line.removesuffix("\r") for text_line in text.split("\n")[:len(raw)]]

    # ---- .npz ----

    def _open_npz(self):
        """The archive, with its outcome and host trace read (each bounded) and its
        records' header checked."""
        import zipfile

        self._bad = f"{self.path}: not a commit-trace .npz"
        try:
            if not self._file.seekable():
                raise UserError(f"{self._bad} that can be read: an .npz trace must be a "
                                "file (a zip archive is read by seeking)")
            self._file.seek(0)
            archive = self._stack.enter_context(zipfile.ZipFile(self._file))
            names = set(archive.namelist())
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            raise UserError(f"{self._bad} ({exc})") from None
        missing = {"records", "outcome", "host_trace"} - {n.removesuffix(".npy") for n in names}
        if missing:
            raise UserError(f"{self._bad} (no {', '.join(sorted(missing))})")
        self.has_cycles = True
        meta = self._small_array(archive, "outcome", OUTCOME_LIMIT)
        host = self._small_array(archive, "host_trace", HOST_TRACE_LIMIT)
        if meta.dtype.kind != "U" or meta.ndim != 0:
            raise UserError(f"{self._bad} (its outcome is not a JSON text)")
        if host.ndim != 1 or host.dtype.kind not in "ui":
            raise UserError(f"{self._bad} (host_trace is not a list of words)")
        try:
            outcome = json.loads(str(meta)) if str(meta) else None
        except ValueError:
            raise UserError(f"{self._bad} (its outcome is not JSON)") from None
        if outcome is not None and not isinstance(outcome, dict):
            raise UserError(f"{self._bad} (its outcome is not a JSON object)")
        self.outcome, self.host_trace = outcome, host
        return archive

    def _member(self, archive, name: str):
        """An archive member opened, past its array header: (stream, shape, dtype)."""
        import zipfile
        import zlib

        try:
            stream = self._stack.enter_context(archive.open(f"{name}.npy"))
            version = np.lib.format.read_magic(stream)
            reader = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                      else np.lib.format.read_array_header_2_0)
            shape, _fortran, dtype = reader(stream)
        except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, TypeError, OSError,
                KeyError) as exc:                  # TypeError: a dtype numpy cannot make
            raise UserError(f"{self._bad} ({name}: {exc})") from None
        if dtype.hasobject:
            raise UserError(f"{self._bad} ({name} holds Python objects)")
        return stream, shape, dtype

    def _read_member(self, name: str, stream, size: int) -> bytes:
        import zipfile
        import zlib

        try:
            data = stream.read(size)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
            raise UserError(f"{self._bad} ({name}: {exc})") from None
        if len(data) != size:
            raise UserError(f"{self._bad} ({name} ends after {len(data)} of {size} bytes)")
        return data

    def _small_array(self, archive, name: str, limit: int) -> np.ndarray:
        stream, shape, dtype = self._member(archive, name)
        size = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if size > limit:
            raise UserError(f"{self._bad} ({name} would take {size} bytes; at most "
                            f"{limit} are read)")
        data = self._read_member(name, stream, size)
        return np.frombuffer(data, dtype=dtype).reshape(shape)

    def _npz_chunks(self):
        stream, shape, dtype = self._member(self._zip, "records")
        if dtype != TRACE_DTYPE or len(shape) != 1:
            raise UserError(f"{self._bad} (records are {dtype}, expected spikekal's trace "
                            "rows)")
        left = shape[0]
        while left:
            count = min(left, CHUNK_ROWS)
            data = self._read_member("records", stream, count * dtype.itemsize)
            yield np.frombuffer(data, dtype=TRACE_DTYPE)
            left -= count


def read_trace(path) -> Trace:
    """A whole trace (``TraceReader``'s records in one array: 36 bytes per record)."""
    with TraceReader(path) as reader:
        chunks = list(reader.chunks())
        records = np.concatenate(chunks) if chunks else np.zeros(0, dtype=TRACE_DTYPE)
        return Trace(records, reader.outcome, reader.host_trace, reader.has_cycles)
