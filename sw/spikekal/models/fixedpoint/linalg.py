"""Matrix arithmetic on symbols: a matrix entry is a float constant (known when the
program is built) or a variable. Products of constants are folded, products with 0 are
dropped, and a sum that is one variable is that variable, so the program holds only
the operations the structure needs (the zero and one entries of F and H cost nothing).

A ``Form`` is a pending sum: a constant, constant multiples of variables and products
of two variables. ``materialize`` turns it into one ``Dot`` writing a new variable in a
given quantity's format (or returns the constant or the single variable it is).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.builder import Builder

Sym = float | ir.Var
CONSTANT_BITS = 24          # a constant multiplier's fraction bits beyond the result's


@dataclass
class Form:
    const: float = 0.0
    lin: list = field(default_factory=list)      # (Var, coefficient)
    quad: list = field(default_factory=list)     # (Var, Var, sign)

    def __add__(self, other: Form) -> Form:
        return Form(self.const + other.const, self.lin + other.lin, self.quad + other.quad)

    def scaled(self, c: float) -> Form:
        if c == 0:
            return Form()
        if self.quad and c not in (1.0, -1.0):
            raise ValueError("a product of two variables can only be scaled by +-1")
        return Form(self.const * c, [(v, k * c) for v, k in self.lin],
                    [(a, b, s * int(c)) for a, b, s in self.quad])

    @property
    def empty(self) -> bool:
        return not self.lin and not self.quad


def sym(x: Sym) -> Form:
    """The form of one symbol."""
    if isinstance(x, ir.Var):
        return Form(lin=[(x, 1.0)])
    return Form(const=float(x))


def product(a: Sym, b: Sym) -> Form:
    """The form of a * b."""
    if isinstance(a, ir.Var):
        if isinstance(b, ir.Var):
            return Form(quad=[(a, b, 1)])
        return Form(lin=[(a, float(b))]) if b != 0 else Form()
    if isinstance(b, ir.Var):
        return Form(lin=[(b, float(a))]) if a != 0 else Form()
    return Form(const=float(a) * float(b))


def times(f: Form, x: Sym) -> Form:
    """The form of f * x, for a form without products of two variables."""
    if f.quad:
        raise ValueError("a product of two variables cannot be multiplied again")
    out = product(f.const, x) if f.const else Form()
    for v, c in f.lin:
        out = out + product(v, x).scaled(c)
    return out


def negate(f: Form) -> Form:
    return Form(-f.const, [(v, -k) for v, k in f.lin], [(a, b, -s) for a, b, s in f.quad])


def matmul(A, B) -> list[list[Form]]:
    """The forms of A @ B (lists of lists of symbols)."""
    n, inner, m = len(A), len(B), len(B[0])
    out = []
    for i in range(n):
        row = []
        for j in range(m):
            f = Form()
            for k in range(inner):
                f = f + product(A[i][k], B[k][j])
            row.append(f)
        out.append(row)
    return out


def transpose(A):
    return [list(col) for col in zip(*A, strict=True)]


class Materializer:
    """Writes forms as Dots in the program of a builder."""

    def __init__(self, b: Builder):
        self.b = b
        self.p = b.p
        self._constants: dict[tuple[str, int], ir.Var] = {}

    def q(self, v: ir.Var) -> int:
        return self.p.quantities[v.quantity]

    def constant_var(self, value: int, quantity: str) -> ir.Var:
        """A program constant (a word holding ``value``), shared by every use."""
        key = (quantity, value)
        if key not in self._constants:
            ir.check32(value, f"a {quantity} constant")
            self._constants[key] = self.b.var(f"const_{quantity}_{value}", quantity, value)
        return self._constants[key]

    def __call__(self, f: Form, name: str, quantity: str) -> Sym:
        """The form as a constant, an existing variable, or a new variable ``name``."""
        f = _merged(f)
        if f.empty:
            return f.const
        q_dst = self.p.quantities[quantity]
        if (not f.quad and len(f.lin) == 1 and f.const == 0 and f.lin[0][1] == 1.0
                and self.q(f.lin[0][0]) == q_dst):
            return f.lin[0][0]
        return self.assign(f, self.b.var(name, quantity))

    def assign(self, f: Form, dst: ir.Var) -> ir.Var:
        """Write the form into the existing variable ``dst`` (always one Dot)."""
        f = _merged(f)
        name, quantity = dst.name, dst.quantity
        q_dst = self.p.quantities[quantity]
        formats = {self.q(a) + self.q(b) for a, b, _ in f.quad}
        if len(formats) > 1:
            raise ValueError(f"{name}: products of different formats {sorted(formats)}")
        pq = formats.pop() if formats else q_dst + CONSTANT_BITS
        shift = pq - q_dst
        if shift < 0:
            raise ValueError(f"{name}: the products' format {pq} is finer than the result's "
                             f"{q_dst}")
        terms = [(a, b, s) if s < 0 else (a, b) for a, b, s in f.quad]
        for v, c in f.lin:
            scaled = c * 2.0 ** (pq - self.q(v))
            k = int(round(scaled))
            if k == 0 or abs(k) > ir.INT32_MAX or abs(scaled - k) > 1e-3 * abs(scaled) + 0.5:
                raise ir.RangeError(f"{name}: constant {c:g} x {v.name} does not fit the product "
                                 f"format (Q{pq - self.q(v)})")
            terms.append((v, k))
        base = None
        if f.const:
            base = self.constant_var(int(round(f.const * 2.0 ** q_dst)), quantity)
        self.b.dot(dst, terms, shift, base=base)
        return dst

    def matrix(self, forms, name: str, quantity: str, symmetric: bool = False):
        out: list[list[Sym]] = [[0.0] * len(forms[0]) for _ in forms]
        for i, row in enumerate(forms):
            for j, f in enumerate(row):
                if symmetric and j < i:
                    out[i][j] = out[j][i]
                else:
                    out[i][j] = self(f, f"{name}[{i}][{j}]", quantity)
        return out

    def vector(self, forms, name: str, quantity: str):
        return [self(f, f"{name}[{i}]", quantity) for i, f in enumerate(forms)]


def _merged(f: Form) -> Form:
    """Equal variables' coefficients added; zero coefficients dropped."""
    lin: dict[ir.Var, float] = {}
    for v, c in f.lin:
        lin[v] = lin.get(v, 0.0) + c
    return Form(f.const, [(v, c) for v, c in lin.items() if c != 0 and math.isfinite(c)], f.quad)
