"""Assembler diagnostics: ``file:line:col: error: message``, collected so all are reported."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Diagnostic:
    """One error or warning at a source position (``file`` None: about the whole program)."""

    severity: str
    message: str
    file: str | None = None
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.col}: " if self.file is not None else ""
        return f"{where}{self.severity}: {self.message}"


class Diagnostics:
    """Collects diagnostics in the order they are found. The error that makes
    ``limits.MAX_ERRORS`` stops the assembly (``LimitReached``), which reports that."""

    def __init__(self):
        self.items: list[Diagnostic] = []
        self.error_count = 0

    def error(self, file, line, col, message):
        from spikekal.toolchain.asm.limits import MAX_ERRORS, LimitReached

        self.items.append(Diagnostic("error", message, file, line, col))
        self.error_count += 1
        if self.error_count == MAX_ERRORS:
            raise LimitReached(col, f"{MAX_ERRORS} errors; assembly stopped (the ones "
                                    "above first)", (file, line))

    def warning(self, file, line, col, message):
        self.items.append(Diagnostic("warning", message, file, line, col))

    def error_at(self, stmt, col, message):
        """An error in statement ``stmt`` (with the macro use it came from, if any)."""
        self.error(stmt.file, stmt.line, col, message + stmt.context)

    def warning_at(self, stmt, col, message):
        self.warning(stmt.file, stmt.line, col, message + stmt.context)

    def program_error(self, message):
        self.items.append(Diagnostic("error", message))

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity == "error"]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity == "warning"]


class AsmError(Exception):
    """Assembly failed; ``diagnostics`` lists every error (and warning) found."""

    def __init__(self, diagnostics: list[Diagnostic]):
        self.diagnostics = diagnostics
        super().__init__("\n".join(str(d) for d in diagnostics))


class SourceError(Exception):
    """An error at one column of the statement being processed (caught per statement)."""

    def __init__(self, col: int, message: str):
        super().__init__(message)
        self.col = col
        self.message = message
