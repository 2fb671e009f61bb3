"""The files a command reads and writes: clear errors, and outputs that never destroy data.

Inputs: ``read_bytes``/``read_text`` name the path in every error (missing, a
directory, unreadable, too large, not UTF-8 at line:col, an empty path); ``-`` is
standard input. ``open_input`` opens one to be streamed (commit traces).

Outputs go through ``Outputs``, which every command uses the same way::

    with Outputs(inputs=[args.source]) as outputs:
        elf = outputs.add("-o", args.output, "wb")   # checked now, before any work
        ...                                          # the command's work
        elf.file.write(data)
    # leaving the block renames every output into place; an exception removes them

``add`` checks an output at once: ``-`` is standard output (for one output only);
otherwise its directory must take a new file (a temporary file is created there
now, so the check is real, for root too), it must not be a directory or a read-only
file, nor the same file as an input or another output by identity (device and
inode, so hard and symbolic links count). The command writes into the temporary
file (or, with ``by_name``, a tool writes to its name); on success every temporary
is completed first, then all are renamed over their targets, so a failure leaves an
existing file as it was and never a partial one; after Ctrl-C (or SIGTERM, SIGHUP)
only the outputs added with ``keep_on_interrupt`` are kept, and no signal cuts the
renames short (``signals_held``). A target that is not a regular file
(``/dev/null``, a FIFO) is written directly, since a rename would replace the device
itself. Write errors (a full disk) become a ``UserError`` naming the path.
``write_file`` writes one file so; ``check_folder`` checks a directory of results
before a long command starts, and ``results_folder`` does so for a block that writes
its files there as it goes. While an ``Outputs`` or a results folder is open, a
reader that closes standard output does not stop the command (``guarded_stdout``):
the files are still written, whole.
"""
from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from spikekal.errors import UserError

STDIO = "-"
# Temporary outputs are named ``.spikekal-XXXXXXXX-NAME`` next to the file they become.
TEMP_PREFIX = ".spikekal-"
# Inputs are read whole; a larger one (or an endless device such as /dev/zero) is refused.
# 64 MiB is past any program, source or CSV the tools can use (traces have their own).
DEFAULT_READ_LIMIT = 64 << 20


def user_cache(part: str):
    """``part/`` of the user's cache folder, where built models, measured clocks and
    hardware figures are kept: ``$SPIKEKAL_CACHE``, else ``$XDG_CACHE_HOME/spikekal``,
    else ``~/.cache/spikekal`` (a ``pathlib.Path``; not created here)."""
    from pathlib import Path

    base = os.environ.get("SPIKEKAL_CACHE")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = str(Path(xdg) / "spikekal") if xdg else str(Path.home() / ".cache" / "spikekal")
    return Path(base) / part


def read_cache_json(path):
    """The JSON data of cache file ``path``, or None when it is missing or unreadable (a
    cache miss, not an error)."""
    import json
    from pathlib import Path

    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def write_cache_json(path, data) -> None:
    """Write ``data`` as JSON to a cache file ``path``, whole or not at all (a rename),
    creating its folder; a cache that cannot be written only costs time, so an OSError is
    ignored."""
    import json
    from pathlib import Path

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temp = path.with_name(f".{path.name}.{os.getpid()}")
        temp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        os.replace(temp, path)
    except OSError:
        pass


def _reason(exc: OSError) -> str:
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, IsADirectoryError):
        return "is a directory, not a file"
    if isinstance(exc, PermissionError):
        return "permission denied"
    return exc.strerror or str(exc)


def read_bytes(path, limit: int = DEFAULT_READ_LIMIT) -> bytes:
    """The contents of ``path`` (``-``: standard input), as a ``UserError`` naming it when
    it cannot be read or holds more than ``limit`` bytes."""
    name = "standard input" if str(path) == STDIO else str(path)
    if name == "":
        raise UserError("cannot read '': an empty path names no file")
    try:
        if str(path) == STDIO and not hasattr(sys.stdin, "buffer"):
            data = sys.stdin.read(limit + 1).encode("utf-8", "surrogateescape")  # a test's
        elif str(path) == STDIO:
            data = _read_at_most(sys.stdin.buffer, limit)
        else:
            with open(path, "rb") as f:
                if stat.S_ISCHR(os.fstat(f.fileno()).st_mode):
                    limit = min(limit, DEFAULT_READ_LIMIT)   # /dev/zero: refused after 64 MiB
                data = _read_at_most(f, limit)
    except OSError as exc:
        raise UserError(f"cannot read {name}: {_reason(exc)}") from None
    if data is None or len(data) > limit:
        raise UserError(f"cannot read {name}: larger than {limit} bytes")
    return data


@contextmanager
def open_input(path):
    """An input opened for reading in binary, piece by piece (``-``: standard input); a
    ``UserError`` naming it when it cannot be opened. For readers that stream a large
    file instead of holding it (commit traces)."""
    name = str(path)
    if name == "":
        raise UserError("cannot read '': an empty path names no file")
    if name == STDIO:
        yield getattr(sys.stdin, "buffer", sys.stdin)
        return
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below, after the caller's block
        if stat.S_ISDIR(os.fstat(f.fileno()).st_mode):
            f.close()
            raise IsADirectoryError
    except OSError as exc:
        raise UserError(f"cannot read {name}: {_reason(exc)}") from None
    with f:
        yield f


def _read_at_most(f, limit: int) -> bytes | None:
    """Up to ``limit + 1`` bytes, None for a regular file known to be larger; read in
    pieces into one buffer (``read(n)`` would reserve n bytes at once)."""
    try:
        st = os.fstat(f.fileno())
    except (OSError, ValueError, AttributeError):
        st = None
    if st is not None and stat.S_ISREG(st.st_mode) and st.st_size > limit:
        return None
    data = bytearray()
    while len(data) <= limit:
        chunk = f.read(min(1 << 20, limit + 1 - len(data)))
        if not chunk:
            break
        data += chunk
    return bytes(data) if len(data) <= limit else None


def decode_text(name: str, data: bytes, errors: str = "strict") -> str:
    """UTF-8 text (a leading byte-order mark dropped); undecodable bytes are a
    ``UserError`` at ``name:line:col`` unless ``errors`` says how to keep them."""
    try:
        return data.decode("utf-8-sig", errors)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise UserError(f"{name}:{line}:{col}: byte {data[exc.start]:#04x} is not UTF-8 "
                        "text (save the file as UTF-8)") from None


def read_text(path, limit: int = DEFAULT_READ_LIMIT, errors: str = "strict") -> str:
    """``read_bytes`` decoded by ``decode_text``."""
    name = "<stdin>" if str(path) == STDIO else str(path)
    return decode_text(name, read_bytes(path, limit), errors)


class _Guarded:
    """A file whose write errors are ``UserError``s naming the output (``label``).

    For standard output and error (``std``) a closed pipe is not an error: the reader
    went away. The stream is pointed at /dev/null (so that later writes, and the
    interpreter's own flush at exit, do not fail again); while the command still has
    files to write (``files_pending``) it goes on, so they are written whole, and
    otherwise the ``BrokenPipeError`` ends it (status 0: nothing was lost)."""

    def __init__(self, file, label: str, std: bool = False):
        self._file = file
        self._label = label
        self._std = std

    def _call(self, method, *args):
        try:
            return getattr(self._file, method)(*args)
        except BrokenPipeError:
            if self._std:
                silence(self._file)
                if files_pending():
                    return None
                raise
            raise UserError(f"{self._label}: cannot write: the reader closed the pipe") from None
        except OSError as exc:
            if self._std:
                silence(self._file)
            raise UserError(f"{self._label}: cannot write: {_reason(exc)}") from None

    def write(self, data):
        return self._call("write", data)

    def writelines(self, lines):
        return self._call("writelines", lines)

    def flush(self):
        return self._call("flush")

    def close(self):
        return self._call("close")

    @property
    def buffer(self):
        return _Guarded(self._file.buffer, self._label, self._std)

    def __getattr__(self, name):
        return getattr(self._file, name)


@contextmanager
def guarded_stdout():
    """While a command runs, a write to standard output or error that fails (a full disk)
    is a ``UserError`` naming it, and a closed pipe ends the command only when it has no
    files left to write; the dispatcher (``spikekal.commands.cli``) runs every command so."""
    saved, saved_err = sys.stdout, sys.stderr
    sys.stdout = _Guarded(saved, "standard output", std=True)
    sys.stderr = _Guarded(saved_err, "standard error", std=True)
    try:
        yield
        sys.stdout.flush()
    finally:
        sys.stdout, sys.stderr = saved, saved_err


def silence(stream) -> None:
    """Point the file descriptor of ``stream`` at /dev/null (after writing to it failed)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


# The outputs of the commands running now (``Outputs`` blocks and result folders), for
# ``files_pending``.
_PENDING: list = []


def files_pending() -> bool:
    """Whether a running command still has a file (not standard output) to write."""
    return any(getattr(p, "pending", True) for p in _PENDING)


@contextmanager
def results_folder(flag: str, path):
    """``check_folder(flag, path)``, then the block is a command writing files there
    (a closed standard output does not stop it: ``files_pending``)."""
    check_folder(flag, path)
    marker = object()
    _PENDING.append(marker)
    try:
        yield
    finally:
        _PENDING.remove(marker)


@dataclass
class Output:
    """One output of a command: write into ``file`` (or, for a tool that opens files
    itself, to the path ``name``); ``Outputs`` puts it in place."""

    flag: str
    path: str
    file: Any                      # a _Guarded stream; None for an output opened by ``name``
    temp: str | None = None        # temporary file renamed to ``target`` on commit
    target: str | None = None
    keep_on_interrupt: bool = False
    name: str | None = None

    @property
    def label(self) -> str:
        return f"{self.flag} {self.path}" if self.flag else self.path


def _identity(path: str):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _new_file_mode(target: str) -> int:
    """The mode the output gets: the replaced file's, else what ``open`` would give."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@dataclass
class Outputs:
    """The outputs of one command run (see the module docstring)."""

    inputs: list = field(default_factory=list)
    items: list[Output] = field(default_factory=list)

    def __enter__(self) -> Outputs:
        _PENDING.append(self)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self.commit()
            elif issubclass(exc_type, KeyboardInterrupt):   # Ctrl-C, SIGTERM, SIGHUP
                self.commit(only_kept=True)
            else:
                self.discard()
        finally:
            if self in _PENDING:
                _PENDING.remove(self)

    @property
    def pending(self) -> bool:
        """Whether a file (not standard output) is still to be written."""
        return any(o.path != STDIO for o in self.items)

    def add(self, flag: str, path, mode: str = "w", *, newline: str | None = None,
            keep_on_interrupt: bool = False, by_name: bool = False) -> Output:
        """Check the output ``path`` of option ``flag`` and open where it will be written
        (``mode`` ``"w"`` for text, ``"wb"`` for bytes). With ``by_name`` nothing is
        opened: a tool that opens files itself writes to ``Output.name`` (a temporary
        file whose name ends like ``path``, so a tool that goes by the extension can)."""
        path = str(path)
        label = f"{flag} {path}" if flag else path
        if path == "":
            raise UserError(f"{flag} '': an empty path names no file".lstrip())
        if path == STDIO:
            if any(o.path == STDIO for o in self.items):
                raise UserError(f"{label}: only one output can go to standard output")
            if by_name:
                return self._keep(Output(flag, path, None, name="/dev/stdout",
                                         keep_on_interrupt=keep_on_interrupt))
            stream = sys.stdout if "b" not in mode else sys.stdout.buffer
            return self._keep(Output(flag, path, _Guarded(stream, "standard output", True),
                                     keep_on_interrupt=keep_on_interrupt))
        target = os.path.realpath(path)
        self._check_identity(label, target)
        try:
            st = os.stat(target)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise UserError(f"{label}: cannot write: {_reason(exc)}") from None
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise UserError(f"{label}: is a directory, not a file")
        if st is not None and not stat.S_ISREG(st.st_mode):  # a device or FIFO: no rename
            if by_name:
                return self._keep(Output(flag, path, None, name=target,
                                         keep_on_interrupt=keep_on_interrupt))
            try:
                file = open(target, mode, newline=newline)  # noqa: SIM115 - closed by Outputs
            except OSError as exc:
                raise UserError(f"{label}: cannot write: {_reason(exc)}") from None
            return self._keep(Output(flag, path, _Guarded(file, label),
                                     keep_on_interrupt=keep_on_interrupt))
        if st is not None and not os.access(target, os.W_OK):
            raise UserError(f"{label}: the file is read-only; not replacing it")
        folder = os.path.dirname(target)
        if not os.path.isdir(folder):
            raise UserError(f"{label}: directory {os.path.dirname(path) or '.'} does not exist")
        try:
            fd, temp = tempfile.mkstemp(dir=folder, prefix=TEMP_PREFIX,
                                        suffix=f"-{os.path.basename(target)}")
        except OSError as exc:
            raise UserError(f"{label}: cannot write in directory "
                            f"{os.path.dirname(path) or '.'}: {_reason(exc)}") from None
        if by_name:
            os.close(fd)
            return self._keep(Output(flag, path, None, temp, target, keep_on_interrupt,
                                     name=temp))
        file = os.fdopen(fd, mode, newline=newline)
        return self._keep(Output(flag, path, _Guarded(file, label), temp, target,
                                 keep_on_interrupt))

    def _check_identity(self, label: str, target: str) -> None:
        ident = _identity(target)
        for name in self.inputs:
            if name is None or str(name) == STDIO:
                continue
            if ident is not None and _identity(str(name)) == ident:
                raise UserError(f"{label}: is the same file as the input {name}; refusing "
                                "to overwrite it")
        for other in self.items:
            if other.target is None:
                continue
            if other.target == target or (ident is not None and _identity(other.target) == ident):
                raise UserError(f"{label}: same file as {other.label}")

    def _keep(self, output: Output) -> Output:
        self.items.append(output)
        return output

    def commit(self, only_kept: bool = False) -> None:
        """Complete every output, then rename the temporary files into place (with
        ``only_kept``, only outputs that keep an interrupted run; others are removed)."""
        chosen = [o for o in self.items if o.keep_on_interrupt or not only_kept]
        try:
            for o in chosen:
                self._finish(o)
        except BaseException:
            self.discard()
            raise
        for o in self.items:
            if o not in chosen:
                self._remove(o)
        with signals_held():      # a signal now takes effect once every output is in place
            for o in chosen:
                if o.temp is not None:
                    assert o.target is not None, "a temporary file has its target"
                    try:
                        os.replace(o.temp, o.target)
                    except OSError as exc:
                        self._remove(o)
                        raise UserError(f"{o.label}: cannot write: {_reason(exc)}") from None
                    o.temp = None
        self.items = []

    def _finish(self, o: Output) -> None:
        """Flush an output to its file (and to the disk, for one about to be renamed)."""
        raw = o.file._file if o.file is not None else None
        try:
            if raw is not None and not raw.closed:  # a writer may have closed it
                o.file.flush()
                if o.temp is not None:
                    os.fsync(raw.fileno())
                if o.path != STDIO:
                    raw.close()
            if o.temp is not None:
                assert o.target is not None, "a temporary file has its target"
                os.chmod(o.temp, _new_file_mode(o.target))
        except OSError as exc:
            raise UserError(f"{o.label}: cannot write: {_reason(exc)}") from None

    def discard(self) -> None:
        """Remove every temporary file: existing outputs stay as they were."""
        for o in self.items:
            self._remove(o)
        self.items = []

    @staticmethod
    def _remove(o: Output) -> None:
        raw = o.file._file if o.file is not None else None
        if raw is not None and o.path != STDIO and not raw.closed:
            with contextlib.suppress(OSError):
                raw.close()
        if o.temp is not None:
            with contextlib.suppress(OSError):
                os.unlink(o.temp)
            o.temp = None


# The signals a command ends on with its outputs cleaned up (spikekal.commands.cli): Ctrl-C,
# ``kill`` and a closed terminal.
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


@contextmanager
def signals_held():
    """Hold STOP_SIGNALS back for the block (delivered when it ends): renaming a set of
    outputs into place is not cut in the middle."""
    import signal

    held = {getattr(signal, name) for name in STOP_SIGNALS if hasattr(signal, name)}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (AttributeError, OSError, ValueError):
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def write_file(path, data: bytes | str, flag: str = "") -> None:
    """Write one whole file at once through ``Outputs`` (the same checks and rename)."""
    with Outputs() as outputs:
        out = outputs.add(flag, path, "wb" if isinstance(data, bytes) else "w")
        out.file.write(data)


def check_folder(flag: str, path) -> None:
    """Before a long command starts: ``path`` is (or can be made) a folder that takes
    new files; it is created if missing."""
    label = f"{flag} {path}"
    if str(path) == "":
        raise UserError(f"{flag} '': an empty path names no folder")
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f"{label}: exists and is not a directory")
    try:
        os.makedirs(path, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=TEMP_PREFIX, suffix="-check")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserError(f"{label}: cannot write in this directory: {_reason(exc)}") from None
