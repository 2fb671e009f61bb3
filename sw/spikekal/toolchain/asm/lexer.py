"""Source text to statements of tokens, following GNU as's lexical rules for RISC-V.

``#`` starts a comment anywhere outside a string, ``/* ... */`` comments may span
lines, ``;`` separates statements on one line. Columns are 1-based, so a
diagnostic can point at the exact character.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from spikekal.toolchain.asm.diagnostics import Diagnostics


@dataclass(frozen=True)
class Token:
    """One lexical token: ``kind`` is ident, num, local, str, reloc or op."""

    kind: str
    text: str
    col: int
    value: Any = None  # num: the int; local: (number, direction "b"/"f"); else None


@dataclass
class Statement:
    """The tokens of one statement and where it came from (for diagnostics and listing)."""

    file: str
    line: int
    source: str
    tokens: list[Token]
    context: str = ""  # " (in macro M used at file:line)" for lines a macro produced


# GNU as escapes; any other escaped character stands for itself (``\q`` is ``q``).
_ESCAPES = {"n": 10, "t": 9, "r": 13, "b": 8, "f": 12, "v": 11}

_TOKEN = re.compile(r"""
    (?P<space>[ \t\r\f\v]+)
  | (?P<comment>\#.*)
  | (?P<block>/\*)
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<badstr>")
  | (?P<char>'(?:\\(?:[0-7]{1,3}|x[0-9a-fA-F]+|.)|[^\\])'?)
  | (?P<local>\d+[bf])(?![0-9A-Za-z_.$])
  | (?P<num>0[xX][0-9a-fA-F]+|0[bB][01]+|\d+)(?P<numtail>[0-9A-Za-z_.$]*)
  | (?P<reloc>%[A-Za-z_][A-Za-z0-9_]*)
  | (?P<ident>[A-Za-z_.$][A-Za-z0-9_.$]*)
  | (?P<op><<|>>|<=|>=|==|!=|<>|&&|\|\||[-+*/%&|^~!()<>,:;=@\\])
""", re.VERBOSE | re.ASCII)    # ASCII: \d is 0-9 only, as GNU as reads digits


def unescape(body: str) -> bytes:
    """The bytes of a string literal's body (between the quotes), with GNU escapes."""
    out = bytearray()
    i = 0
    while i < len(body):
        c = body[i]
        if c != "\\":
            out += c.encode("utf-8", "surrogateescape")  # a byte that was not UTF-8 stays
            i += 1
            continue
        nxt = body[i + 1]
        octal = re.match(r"[0-7]{1,3}", body[i + 1:])
        hexadecimal = re.match(r"x([0-9a-fA-F]+)", body[i + 1:])
        if octal:
            out.append(int(octal.group(), 8) & 0xFF)
            i += 1 + len(octal.group())
        elif hexadecimal:
            out.append(int(hexadecimal.group(1), 16) & 0xFF)
            i += 1 + len(hexadecimal.group())
        else:
            out += (bytes([_ESCAPES[nxt]]) if nxt in _ESCAPES
                    else nxt.encode("utf-8", "surrogateescape"))
            i += 2
    return bytes(out)


# GNU as keeps larger literals as bignums, which only .octa and floats take (neither
# is supported here); for an instruction or a smaller datum it reports or truncates them.
MAX_LITERAL = (1 << 64) - 1


def _number(text: str) -> int:
    """GNU integer syntax: 0x hex, 0b binary, leading-0 octal, else decimal."""
    low = text.lower()
    if low.startswith("0x"):
        return int(text[2:], 16)
    if low.startswith("0b"):
        return int(text[2:], 2)
    if len(text) > 1 and text[0] == "0":
        return int(text, 8)
    if len(text) > 20:  # more digits than 2^64 has; int() would also refuse 4300 and more
        return MAX_LITERAL + 1
    return int(text)


def _bad_character(c: str) -> str:
    if "\udc80" <= c <= "\udcff":  # a byte the UTF-8 decoder kept (surrogateescape)
        return (f"byte {ord(c) - 0xdc00:#04x} is not UTF-8 text (such bytes may appear "
                "only in comments and strings)")
    return f"unexpected character {c!r}"


def tokenize(filename: str, text: str, diags: Diagnostics, first_line: int = 1
             ) -> list[Statement]:
    """Split ``text`` into statements (lines numbered from ``first_line``); lexical
    errors go to ``diags``."""
    statements: list[Statement] = []
    in_block = None  # (line, column) of an open /* comment
    for lineno, line in enumerate(text.split("\n"), start=first_line):   # as GNU as: \n only
        line = line.removesuffix("\r")
        tokens: list[Token] = []
        pos = 0
        if in_block:
            end = line.find("*/")
            if end < 0:
                continue
            in_block = None
            pos = end + 2
        while pos < len(line):
            m = _TOKEN.match(line, pos)
            col = pos + 1
            if m is None:                # said once: the line's statements would only
                diags.error(filename, lineno, col, _bad_character(line[pos]))
                tokens = []              # cause follow-on errors
                break
            kind = m.lastgroup if m.lastgroup != "numtail" else "num"
            assert kind is not None, "every alternative of the token pattern is a named group"
            pos = m.end()
            if kind == "space":
                continue
            if kind == "comment":
                break
            if kind == "block":
                end = line.find("*/", pos)
                if end < 0:
                    in_block = (lineno, col)
                    break
                pos = end + 2
                continue
            if kind == "badstr":
                diags.error(filename, lineno, col, "unterminated string")
                tokens = []  # the line's statements would only cause follow-on errors
                break
            tok_text = m.group()
            if kind == "str":
                tokens.append(Token("str", tok_text, col, unescape(tok_text[1:-1])))
            elif kind == "char":
                body = tok_text[1:]
                if body.endswith("'") and len(body) > 1:
                    body = body[:-1]
                tokens.append(Token("num", tok_text, col, unescape(body)[0]))
            elif kind == "num":
                try:
                    if m.group("numtail"):
                        raise ValueError
                    value = _number(tok_text)
                    if value > MAX_LITERAL:
                        diags.error(filename, lineno, col, f"constant {tok_text[:24]}"
                                    f"{'...' if len(tok_text) > 24 else ''} does not fit in "
                                    "64 bits")
                        value = 0
                    tokens.append(Token("num", tok_text, col, value))
                except ValueError:
                    diags.error(filename, lineno, col, f"bad number {tok_text!r} (a leading 0 "
                                                       "means octal)" if tok_text[:1] == "0"
                                and tok_text[1:2].isdigit() else f"bad number {tok_text!r}")
            elif kind == "local":
                tokens.append(Token("local", tok_text, col, (int(tok_text[:-1]), tok_text[-1])))
            else:
                tokens.append(Token(kind, tok_text, col))
        _split_statements(filename, lineno, line, tokens, statements)
    if in_block:  # GNU: "end of file in multiline comment"
        diags.warning(filename, *in_block, "end of file inside this /* comment: the rest of "
                                           "the file is part of it")
    return statements


def _split_statements(filename, lineno, line, tokens, out):
    """Append one Statement per ``;``-separated part of a line's tokens."""
    current: list[Token] = []
    for tok in tokens + [Token("op", ";", len(line) + 1)]:
        if tok.kind == "op" and tok.text == ";":
            if current:
                out.append(Statement(filename, lineno, line, current))
            current = []
        else:
            current.append(tok)
