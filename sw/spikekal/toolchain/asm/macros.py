"""GNU ``.macro`` / ``.endm`` definitions and their textual expansion.

A body is kept as source lines; an invocation substitutes ``\\param`` by the
argument text, ``\\@`` by the number of macro expansions so far in the file and
removes ``\\()`` (a separator), then the lines are lexed again with the line
numbers of the body, as GNU does.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.lexer import Statement, Token

NAME = re.compile(r"[A-Za-z_.$][A-Za-z0-9_.$]*")


@dataclass(frozen=True)
class Param:
    """One macro parameter: its name, default text and whether it must be given."""

    name: str
    default: str = ""
    required: bool = False


@dataclass
class Macro:
    """A macro's parameters and body lines ``(line number, text)``."""

    name: str
    params: list[Param]
    lines: list[tuple[int, str]]

    def expand(self, args: list[tuple[str, int]], count: int, col: int) -> list[tuple[int, str]]:
        """The body with ``args`` (text, column) substituted; ``count`` is ``\\@``."""
        if len(args) > len(self.params):
            raise SourceError(args[len(self.params)][1], f"macro {self.name} takes at most "
                                                         f"{len(self.params)} argument(s)")
        values = {}
        for i, param in enumerate(self.params):
            text = args[i][0] if i < len(args) else ""
            if not text and param.required:
                raise SourceError(col, f"macro {self.name}: missing value for required "
                                       f"parameter {param.name}")
            values[param.name] = text or param.default

        def substitute(m: re.Match) -> str:
            word = m.group(1)
            if word == "@":
                return str(count)
            if word == "()":
                return ""
            return values.get(word, m.group())  # GNU leaves other \names (e.g. an .irp's)

        pattern = re.compile(r"\\(@|\(\)|[A-Za-z_.$][A-Za-z0-9_.$]*)")
        return [(line, pattern.sub(substitute, text)) for line, text in self.lines]


def parse_params(text: str, col: int) -> list[Param]:
    """``a, b=1, c:req`` (commas or spaces between parameters)."""
    params = []
    for part in re.sub(r"\s*=\s*", "=", text).replace(",", " ").split():
        name, _, default = part.partition("=")
        name, _, qualifier = name.partition(":")
        if not NAME.fullmatch(name) or qualifier not in ("", "req"):
            raise SourceError(col, f"bad macro parameter {part!r}")
        params.append(Param(name, default, qualifier == "req"))
    return params


BLOCKS = {".macro": ({".macro"}, ".endm"), ".rept": ({".rept", ".irp", ".irpc"}, ".endr")}
BLOCKS[".irp"] = BLOCKS[".irpc"] = BLOCKS[".rept"]


def block_end(statements: list[Statement], start: int) -> int:
    """The index of the ``.endm``/``.endr`` closing the block opened at ``start``."""
    head = statements[start].tokens[0]
    openers, closer = BLOCKS[head.text]
    depth = 1
    for j in range(start + 1, len(statements)):
        word = statements[j].tokens[0].text
        depth += (word in openers) - (word == closer)
        if depth == 0:
            return j
    raise SourceError(head.col, f"{head.text} without a matching {closer}")


def source_lines(statements: list[Statement]) -> list[tuple[int, str]]:
    """The distinct source lines ``(number, text)`` the statements come from."""
    lines, seen = [], set()
    for stmt in statements:
        if stmt.line not in seen:
            seen.add(stmt.line)
            lines.append((stmt.line, stmt.source))
    return lines


def argument_texts(stmt: Statement, tokens: list[Token]) -> list[tuple[str, int]]:
    """The invocation's arguments as written: comma-separated source text and columns."""
    if not tokens:
        return []
    args: list[tuple[str, int]] = []
    current: list[Token] = []
    for tok in tokens:
        if tok.kind == "op" and tok.text == "," and not _open(current):
            args.append(_text(stmt, current, tok.col))
            current = []
        else:
            current.append(tok)
    args.append(_text(stmt, current, tokens[-1].col + 1))
    return args


def _text(stmt: Statement, tokens: list[Token], col: int) -> tuple[str, int]:
    if not tokens:
        return "", col
    first, last = tokens[0], tokens[-1]
    return stmt.source[first.col - 1:last.col - 1 + len(last.text)], first.col


def _open(tokens: list[Token]) -> bool:
    """True inside unbalanced parentheses (a comma there does not split arguments)."""
    depth = 0
    for tok in tokens:
        depth += (tok.text == "(") - (tok.text == ")")
    return depth > 0


def nested_context(use: str, outer: str) -> str:
    """The ``(in macro M used at FILE:LINE)`` note of a line a macro produced, inside the
    note ``outer`` of the line that used it: a use repeated level after level (a
    recursive macro) is said once, with its count."""
    found = re.match(rf" \({re.escape(use)}(?:, (\d+) levels)?\)", outer)
    if found is None:
        return f" ({use})" + outer
    return f" ({use}, {int(found[1] or 1) + 1} levels)" + outer[found.end():]
