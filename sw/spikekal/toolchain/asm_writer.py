"""Assembly text written line by line, for the generators that emit it (the Spike-Kal
code generator, the software NFU): instructions indented, labels at the margin, comments
aligned at a column, and numbered local labels."""
from __future__ import annotations


class AsmWriter:
    """Lines of assembly; a comment starts at ``comment_column`` (after ``separator``)."""

    def __init__(self, comment_column: int, separator: str = ""):
        self.lines: list[str] = []
        self.comment_column, self.separator = comment_column, separator
        self._numbered = 0

    def ins(self, text: str, comment: str = "") -> None:
        """One instruction or directive, indented."""
        self._line(f"    {text}", comment)

    def label(self, name: str, comment: str = "") -> None:
        self._line(f"{name}:", comment)

    def raw(self, line: str) -> None:
        """A line as it is (a comment block, a section directive at the margin)."""
        self.lines.append(line)

    def blank(self) -> None:
        self.lines.append("")

    def numbered(self, prefix: str) -> str:
        """A label name not given before: ``prefix`` and a running number."""
        self._numbered += 1
        return f"{prefix}{self._numbered}"

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"

    def _line(self, line: str, comment: str) -> None:
        self.lines.append(f"{line:<{self.comment_column}}{self.separator}# {comment}"
                          if comment else line)
