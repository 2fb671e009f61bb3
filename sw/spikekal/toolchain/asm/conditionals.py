"""GNU conditional assembly: ``.if`` and its relatives, ``.elseif``, ``.else``, ``.endif``."""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.toolchain.asm import expr
from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.lexer import Statement
from spikekal.toolchain.asm.operands import split_operands

# .ifXX EXPR: assemble when the comparison of EXPR with 0 holds.
COMPARISONS = {".if": lambda v: v != 0, ".ifne": lambda v: v != 0, ".ifeq": lambda v: v == 0,
               ".ifgt": lambda v: v > 0, ".ifge": lambda v: v >= 0, ".iflt": lambda v: v < 0,
               ".ifle": lambda v: v <= 0}
DEFINED = {".ifdef": True, ".ifndef": False, ".ifnotdef": False}
WORDS = set(COMPARISONS) | set(DEFINED) | {".elseif", ".else", ".endif"}


@dataclass
class _Frame:
    parent_active: bool
    active: bool
    taken: bool
    stmt: Statement
    seen_else: bool = False


class Conditions:
    """The ``.if`` nesting of one file: whether the current lines are assembled."""

    def __init__(self):
        self.stack: list[_Frame] = []

    @property
    def active(self) -> bool:
        return not self.stack or self.stack[-1].active

    def handle(self, asm, stmt) -> None:
        """Process one conditional directive (the first token of ``stmt``)."""
        head = stmt.tokens[0]
        word = head.text
        if word in COMPARISONS or word in DEFINED:
            frame = _Frame(self.active, False, False, stmt)
            self.stack.append(frame)  # pushed first: an error must not unbalance the nesting
            if frame.parent_active:
                frame.active = frame.taken = self._condition(asm, stmt)
            return
        if not self.stack:
            raise SourceError(head.col, f"{word} without a matching .if")
        frame = self.stack[-1]
        if word == ".endif":
            self.stack.pop()
            return
        if frame.seen_else:
            raise SourceError(head.col, f"{word} after .else")
        if word == ".else":
            frame.seen_else = True
            frame.active = frame.parent_active and not frame.taken
            return
        frame.active = False
        if frame.parent_active and not frame.taken:
            stmt = _as_if(stmt)
            frame.active = frame.taken = self._condition(asm, stmt)

    def _condition(self, asm, stmt) -> bool:
        head = stmt.tokens[0]
        ops = split_operands(stmt.tokens[1:], len(stmt.source) + 1)
        if len(ops) != 1:
            raise SourceError(head.col, f"{head.text} takes 1 operand, got {len(ops)}")
        if head.text in DEFINED:
            tok = ops[0].tokens[0]
            if len(ops[0].tokens) != 1 or tok.kind != "ident":
                raise SourceError(ops[0].col, f"{head.text} needs a symbol name")
            return (tok.text in asm.scope.symbols) == DEFINED[head.text]
        value = asm.const(expr.parse(ops[0].tokens, ops[0].end_col, asm.scope))
        return COMPARISONS[head.text](value)

    def finish(self, diags) -> None:
        """Report every ``.if`` still open at the end of the file."""
        for frame in self.stack:
            head = frame.stmt.tokens[0]
            diags.error_at(frame.stmt, head.col, f"{head.text} without a matching .endif")
        self.stack.clear()


def _as_if(stmt):
    """``.elseif EXPR`` evaluated as ``.if EXPR``."""
    head = stmt.tokens[0]
    tokens = [type(head)(head.kind, ".if", head.col)] + stmt.tokens[1:]
    return type(stmt)(stmt.file, stmt.line, stmt.source, tokens)
