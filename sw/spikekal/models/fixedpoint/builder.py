"""Writing a fixed-point program: variables, and operations appended to the current
block (``with b.block(list)``, ``with b.when(cond)`` / ``b.otherwise()``)."""
from __future__ import annotations

from contextlib import contextmanager

from spikekal.models.fixedpoint import ir


class Builder:
    """Appends operations to the block being written; folds what is known at build time
    (a term with a zero factor is dropped)."""

    def __init__(self, program: ir.IntProgram):
        self.p = program
        self.ops: list | None = None
        self._last_if: ir.If | None = None

    # ---- blocks ------------------------------------------------------------------------
    def _append(self, op) -> None:
        """Append ``op`` to the block being written."""
        assert self.ops is not None, "an operation outside a block"
        self.ops.append(op)

    @contextmanager
    def block(self, ops: list):
        outer, self.ops = self.ops, ops
        try:
            yield
        finally:
            self.ops = outer

    @contextmanager
    def when(self, cond: ir.Var):
        """``if cond != 0:`` the operations written inside."""
        node = ir.If(cond)
        self._append(node)
        with self.block(node.then):
            yield
        self._last_if = node

    @contextmanager
    def otherwise(self):
        """The else branch of the ``when`` just closed."""
        node, self._last_if = self._last_if, None
        assert node is not None, "otherwise() follows a when()"
        with self.block(node.orelse):
            yield

    # ---- variables ---------------------------------------------------------------------
    def var(self, name: str, quantity: str, value: int = 0) -> ir.Var:
        return self.p.var(name, quantity, value)

    def vector(self, name: str, quantity: str, values) -> list[ir.Var]:
        return [self.var(f"{name}[{i}]", quantity, int(v)) for i, v in enumerate(values)]

    def matrix(self, name: str, quantity: str, values) -> list[list[ir.Var]]:
        return [[self.var(f"{name}[{i}][{j}]", quantity, int(v)) for j, v in enumerate(row)]
                for i, row in enumerate(values)]

    def temp(self, name: str, quantity: str) -> ir.Var:
        return self.var(name, quantity)

    # ---- operations --------------------------------------------------------------------
    def dot(self, dst, terms, shift: int = 0, base=None, shift_var=None) -> ir.Var:
        kept = tuple(t for t in terms if not (_zero(t[0]) or _zero(t[1])))
        if base is not None and (shift < 0 or shift_var is not None):
            raise ValueError("a Dot's base needs a fixed shift >= 0")
        self._append(ir.Dot(dst, kept, shift, base, shift_var))
        return dst

    def copy(self, dst, a) -> ir.Var:
        return self.dot(dst, [(a, 1)])

    def add(self, dst, a, b) -> ir.Var:
        return self.dot(dst, [(a, 1), (b, 1)])

    def sub(self, dst, a, b) -> ir.Var:
        return self.dot(dst, [(a, 1), (b, 1, -1)])

    def mul(self, dst, a, b, shift: int) -> ir.Var:
        return self.dot(dst, [(a, b)], shift)

    def scale(self, dst, a, shift: int) -> ir.Var:
        """dst = a 2^-shift, rounded (a negative shift multiplies, saturating)."""
        return self.dot(dst, [(a, 1)], shift)

    def clamp(self, dst, a, lo, hi) -> ir.Var:
        self._append(ir.Clamp(dst, a, lo, hi))
        return dst

    def select(self, dst, cond, a, b) -> ir.Var:
        self._append(ir.Select(dst, cond, a, b))
        return dst

    def compare(self, dst, a, relation: str, b) -> ir.Var:
        if relation not in ir.RELATIONS:
            raise ValueError(f"unknown relation {relation!r}")
        self._append(ir.Compare(dst, a, relation, b))
        return dst

    def abs(self, dst, a) -> ir.Var:
        self._append(ir.Abs(dst, a))
        return dst

    def bitlen(self, dst, a) -> ir.Var:
        self._append(ir.Bitlen(dst, a))
        return dst

    def pow2exp(self, dst, a) -> ir.Var:
        self._append(ir.Pow2Exp(dst, a))
        return dst

    def profile(self, tag: str) -> None:
        self._append(ir.Profile(tag))

    def mark(self, name: str) -> None:
        self._append(ir.Mark(name))

    def recip(self, dst, exponent, a) -> ir.Var:
        self._append(ir.Recip(dst, exponent, a))
        return dst

    def nfu(self, name: str, rd=None, rs1=0, rs2=0, imm: int = 0):
        self._append(ir.Nfu(name, rd, rs1, rs2, imm))
        return rd

    def emit(self, a) -> None:
        self._append(ir.Emit(a))

    def load_obs(self, dst, missing) -> None:
        self._append(ir.LoadObs(tuple(dst), missing))


def _zero(a) -> bool:
    return isinstance(a, int) and a == 0
