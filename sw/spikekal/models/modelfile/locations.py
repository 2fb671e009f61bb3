"""Where each key and array element of a TOML text starts: the line numbers a model
file's errors name.

``tomllib`` parses the file but keeps no positions, so this scanner walks the same text
(already known to be valid TOML) and records the line of every key, table header and
array element under its path: ``("model", "f", 1)`` is the second element of ``f`` in
table ``[model]``, ``("model", "Q", 2, 0)`` the first entry of the third row of ``Q``.
"""
from __future__ import annotations

import bisect
import contextlib

Path = tuple


class Locations:
    """The line of each path of a TOML text (``line(path)``: the nearest known prefix)."""

    def __init__(self, text: str):
        self.lines: dict[Path, int] = {}
        self._starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
        # valid TOML this scanner does not follow keeps the lines found so far
        with contextlib.suppress(IndexError, ValueError):
            _Scanner(text, self).document()

    def line_at(self, offset: int) -> int:
        return bisect.bisect_right(self._starts, offset)

    def line(self, path: Path) -> int:
        """The line where ``path`` (or, if it is not in the text, its longest prefix that
        is) starts; 1 when nothing of it is."""
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return 1


class _Scanner:
    """A reader of TOML's syntax, just far enough to find where each value starts."""

    def __init__(self, text: str, out: Locations):
        self.t, self.i, self.out = text, 0, out

    # ---- characters ----------------------------------------------------------------------
    def peek(self) -> str:
        return self.t[self.i] if self.i < len(self.t) else ""

    def skip(self, newlines: bool) -> None:
        """Spaces and comments (and newlines, if asked)."""
        while self.i < len(self.t):
            ch = self.t[self.i]
            if ch in " \t\r" or (newlines and ch == "\n"):
                self.i += 1
            elif ch == "#":
                while self.i < len(self.t) and self.t[self.i] != "\n":
                    self.i += 1
            else:
                return

    def record(self, path: Path) -> None:
        self.out.lines.setdefault(path, self.out.line_at(self.i))

    # ---- the document ----------------------------------------------------------------------
    def document(self) -> None:
        table: Path = ()
        arrays: dict[Path, int] = {}
        while True:
            self.skip(newlines=True)
            if self.i >= len(self.t):
                return
            if self.peek() == "[":
                many = self.t.startswith("[[", self.i)
                self.i += 2 if many else 1
                start = self.i
                path = self.key()
                self.skip(newlines=False)
                self.i += 2 if many else 1
                if many:
                    arrays[path] = arrays.get(path, -1) + 1
                    path = path + (arrays[path],)
                table = path
                self.out.lines.setdefault(table, self.out.line_at(start))
                continue
            self.record(table + self.key_start())
            path = table + self.key()
            self.skip(newlines=False)
            self.i += 1                                   # '='
            self.value(path)

    def key_start(self) -> Path:
        """The key about to be read, without consuming it (for its line)."""
        saved = self.i
        path = self.key()
        self.i = saved
        return path

    def key(self) -> Path:
        """A dotted key: bare or quoted parts."""
        parts = []
        while True:
            self.skip(newlines=False)
            ch = self.peek()
            if ch in "\"'":
                parts.append(self.string())
            else:
                start = self.i
                while self.peek() and (self.peek().isalnum() or self.peek() in "_-"):
                    self.i += 1
                if self.i == start:
                    raise ValueError("a key expected")
                parts.append(self.t[start:self.i])
            self.skip(newlines=False)
            if self.peek() != ".":
                return tuple(parts)
            self.i += 1

    # ---- values ----------------------------------------------------------------------------
    def value(self, path: Path) -> None:
        self.skip(newlines=False)
        self.record(path)
        ch = self.peek()
        if ch == "[":
            self.i += 1
            index = 0
            while True:
                self.skip(newlines=True)
                if self.peek() == "]":
                    self.i += 1
                    return
                self.value(path + (index,))
                index += 1
                self.skip(newlines=True)
                if self.peek() == ",":
                    self.i += 1
        elif ch == "{":
            self.i += 1
            while True:
                self.skip(newlines=False)
                if self.peek() == "}":
                    self.i += 1
                    return
                self.record(path + self.key_start())
                key = self.key()
                self.skip(newlines=False)
                self.i += 1                               # '='
                self.value(path + key)
                self.skip(newlines=False)
                if self.peek() == ",":
                    self.i += 1
        elif ch in "\"'":
            self.string()
        else:
            while self.peek() and self.peek() not in ",]}\n#":
                self.i += 1

    def string(self) -> str:
        """A basic, literal or multi-line string; returns its raw text."""
        quote = self.peek()
        triple = self.t.startswith(quote * 3, self.i)
        delimiter = quote * 3 if triple else quote
        self.i += len(delimiter)
        start = self.i
        while not self.t.startswith(delimiter, self.i):
            if self.i >= len(self.t):
                raise ValueError("an unterminated string")
            if quote == '"' and self.t[self.i] == "\\":
                self.i += 1
            self.i += 1
        text = self.t[start:self.i]
        self.i += len(delimiter)
        return text
