"""Operand syntax: splitting at commas and recognising registers, ``off(reg)``, CSRs, fence sets.

An operand is classified by its shape alone: ``reg`` (a register name), ``mem``
(an optional offset followed by ``(reg)``) or ``expr`` (anything else), so that
an instruction's forms can be matched before any value is known.
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.toolchain.asm import expr
from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.lexer import Token
from spikekal.isa.table import CSRS, REGISTERS

FENCE_BITS = {"i": 8, "o": 4, "r": 2, "w": 1}


@dataclass
class Operand:
    """The tokens of one operand and the columns it spans."""

    tokens: list[Token]
    col: int
    end_col: int

    @property
    def shape(self) -> str:
        """``reg``, ``mem`` or ``expr``."""
        if register_number(self) is not None:
            return "reg"
        return "mem" if _mem_split(self.tokens) is not None else "expr"

    @property
    def text(self) -> str:
        """The operand as written (spaces kept only between two words)."""
        out = ""
        previous: list[Token | None] = [None, *self.tokens]
        for prev, tok in zip(previous, self.tokens, strict=False):
            wordy = prev is not None and prev.kind != "op" and tok.kind != "op"
            out += (" " if wordy else "") + tok.text
        return out


def split_operands(tokens: list[Token], end_col: int, allow_empty: bool = False
                   ) -> list[Operand]:
    """Operands separated by top-level commas (commas inside parentheses do not split);
    directives may leave one empty (``.balign 8,,4``)."""
    if not tokens:
        return []
    parts: list[Operand] = []
    current: list[Token] = []
    depth = 0
    start = tokens[0].col
    for tok in tokens:
        if tok.kind == "op" and tok.text == "," and depth == 0:
            if not current and not allow_empty:
                raise SourceError(tok.col, "missing operand before ','")
            parts.append(Operand(current, current[0].col if current else start, tok.col))
            current, start = [], tok.col + 1
            continue
        if tok.kind == "op" and tok.text == "(":
            depth += 1
        elif tok.kind == "op" and tok.text == ")":
            depth -= 1
        current.append(tok)
    if not current and not allow_empty:
        raise SourceError(end_col, "missing operand after ','")
    parts.append(Operand(current, current[0].col if current else start, end_col))
    return parts


def register_number(op: Operand) -> int | None:
    """The register an operand names, or None if it is not a lone register name."""
    if len(op.tokens) == 1 and op.tokens[0].kind == "ident":
        return REGISTERS.get(op.tokens[0].text)
    return None


def _mem_split(tokens: list[Token]):
    """``(offset tokens, base register token)`` for ``off(reg)`` / ``(reg)``, else None."""
    if (len(tokens) >= 3 and tokens[-1].text == ")" and tokens[-3].text == "("
            and tokens[-2].kind == "ident" and tokens[-2].text in REGISTERS):
        return tokens[:-3], tokens[-2]
    return None


def register(op: Operand) -> int:
    number = register_number(op)
    if number is None:
        raise SourceError(op.col, f"expected a register, found {op.text!r}")
    return number


def expression(op: Operand, names):
    """The expression tree of an immediate operand (a register here is an error)."""
    if register_number(op) is not None:
        raise SourceError(op.col, f"expected an immediate, found register {op.text}")
    return expr.parse(op.tokens, op.end_col, names)


def memory(op: Operand, names):
    """``(offset expression, base register)`` of an ``off(reg)`` operand."""
    split = _mem_split(op.tokens)
    if split is None:
        raise SourceError(op.col, f"expected an address 'offset(register)', found {op.text!r}")
    offset_tokens, base = split
    offset = (expr.parse(offset_tokens, base.col - 1, names) if offset_tokens
              else expr.Num(0, op.col))
    return offset, REGISTERS[base.text]


def csr(op: Operand, names):
    """A CSR operand: a name from the table's ``CSRS`` or a number expression."""
    if len(op.tokens) == 1 and op.tokens[0].kind == "ident" and op.tokens[0].text in CSRS:
        return expr.Num(CSRS[op.tokens[0].text], op.col)
    return expression(op, names)


def fence_set(op: Operand) -> int:
    """The 4-bit pred/succ set written as letters from ``iorw`` (e.g. ``rw``)."""
    text = op.tokens[0].text if len(op.tokens) == 1 else ""
    if not text or any(c not in FENCE_BITS for c in text) or len(set(text)) != len(text):
        raise SourceError(op.col, f"expected a fence set of the letters i, o, r, w, found "
                                  f"{op.text!r}")
    return sum(FENCE_BITS[c] for c in text)
