"""A model's expressions (SymPy, numeric coefficients) lowered into forms of the
fixed-point program: sums, products, integer powers and sin/cos of the state.

An expression is expanded into monomials over its generators, the states and the
sin/cos of state expressions (``monomials``). A constant term is folded, a monomial of
one generator is a constant multiple of a variable, and a longer one a chain of
products: the coefficient times the first factors materialized in the ``model``
quantity, times the last factor (a state where the monomial has one) in the form; the
products of one form share one format, the others are materialized apart. A sin or cos
is reduced to t = u / (pi/2) with u in [-pi/2, pi/2] (the nearest multiple of 2 pi
subtracted, then folded by sin(x) = sin(+-pi - x)) in the ``sine`` quantity, whose 29
fraction bits hold the fold's and the polynomial's constants to 2^-29, and evaluated by
an odd polynomial of degree 9 (``SINE``, a least-squares fit on Chebyshev nodes: at most
3.4e-9 off); cos(x) is sin(x + pi/2). Nothing divides.

``model_peak`` is the range analysis of the same intermediates in floats, from which
``formats.derive`` picks the model quantity's format.
"""
from __future__ import annotations

import math

from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.linalg import Form, Sym, product, sym

# sin(u) ~ u (c1 + u^2 (c3 + u^2 (c5 + u^2 (c7 + u^2 c9)))) on [-pi/2, pi/2]
SINE = (0.9999999764620074, -0.16666647559931103, 0.00833289865160071,
        -0.0001980083002918881, 2.5903585425812725e-06)
SINE_MACS = 3 + 1 + len(SINE)          # turns, reduction, t; t^2, the Horner steps and t p
RECIPROCAL_TWO_PI_BITS = 30            # round(x / 2 pi) as x 2^30 / (2 pi), shifted back


def monomials(expr, states) -> list[tuple[float, list]]:
    """(coefficient, factors) of ``expr`` expanded over its generators (the states and
    the sin/cos of state expressions, in that order); the factors of a monomial are
    generators, repeated by their power, the sin/cos first."""
    import sympy

    expr = sympy.expand(expr)
    trig = sorted({a for a in expr.atoms(sympy.sin, sympy.cos) if a.has(*states)}, key=str)
    generators = trig + list(states)
    if not expr.has(*states):
        return [(float(expr), [])] if expr != 0 else []
    out = []
    for powers, coefficient in sympy.Poly(expr, *generators).terms():
        factors = [g for g, p in zip(generators, powers, strict=True) for _ in range(p)]
        out.append((float(coefficient), factors))
    return out


class ExpressionWriter:
    """Lowers expressions at one state ``x`` (program symbols, one per state symbol):
    sin/cos and partial products computed once and shared by every expression of the
    same call (the prior and the Jacobian at x)."""

    def __init__(self, k, states, x, prefix: str):
        self.k, self.prefix = k, prefix
        self.value_of = dict(zip(states, x, strict=True))
        self.states = tuple(states)
        self._shared: dict = {}

    def q(self, v: Sym) -> int:
        return self.k.p.quantities[v.quantity] if isinstance(v, ir.Var) else 0

    # ---- expressions -----------------------------------------------------------------------
    def form(self, expr, quantity: str) -> Form:
        """The form of ``expr``, to be written in ``quantity``."""
        out = Form()
        quads: dict[int, Form] = {}
        for coefficient, factors in monomials(expr, self.states):
            if not factors:
                out = out + sym(coefficient)
                continue
            values = [self._generator(g) for g in factors]
            if len(values) == 1:
                out = out + product(values[0], coefficient)
                continue
            head = self._chain(coefficient, factors[:-1], values[:-1])
            term = product(head, values[-1])
            fmt = self.q(head) + self.q(values[-1])
            quads[fmt] = quads.get(fmt, Form()) + term
        if quads:
            keep = max(quads, key=lambda f: len(quads[f].quad))
            for fmt, f in quads.items():
                if fmt == keep:
                    out = out + f
                else:
                    out = out + sym(self.k.mat(f, self._name("apart"), quantity))
        return out

    def value(self, expr, name: str, quantity: str) -> Sym:
        """``expr`` materialized (a constant, an existing variable or a new one)."""
        return self.k.mat(self.form(expr, quantity), self.prefix + name, quantity)

    def _chain(self, coefficient: float, factors: list, values: list) -> Sym:
        """coefficient x the factors, materialized in the model quantity (shared)."""
        key = (coefficient, tuple(factors))
        if key in self._shared:
            return self._shared[key]
        if len(values) == 1:
            f = product(values[0], coefficient)
        else:
            f = product(self._chain(coefficient, factors[:-1], values[:-1]), values[-1])
        out = self.k.mat(f, self._name("prod"), "model")
        self._shared[key] = out
        return out

    def _generator(self, g) -> Sym:
        """A state's symbol, or a sin/cos computed once."""
        import sympy

        if g in self.value_of:
            return self.value_of[g]
        if g not in self._shared:
            shift = math.pi / 2 if isinstance(g, sympy.cos) else 0.0
            self._shared[g] = self._sine(g.args[0], shift, str(g))
        return self._shared[g]

    def _name(self, what: str) -> str:
        self._count = getattr(self, "_count", 0) + 1
        return f"{self.prefix}{what}{self._count}"

    # ---- sin and cos -----------------------------------------------------------------------
    def _sine(self, argument, shift: float, label: str) -> ir.Var:
        """sin(argument + shift) in the model quantity: the nearest multiple of 2 pi
        subtracted (to 2^-(q_x + 8) or finer), t = r / (pi/2) in the sine quantity (29
        fraction bits), folded into [-1, 1] by sin(x) = sin(+-pi - x) (exact constants
        there), the polynomial in t, the result in the model quantity. The result is within
        1.5 units of the state format's last place of sin of the angle the state holds."""
        k, b, mat = self.k, self.k.b, self.k.mat
        q_x, q_t = k.p.quantities["state"], k.p.quantities["sine"]
        a = mat(self.form(argument, "state") + sym(shift), f"{self.prefix}arg[{label}]",
                "state")
        if not isinstance(a, ir.Var):
            raise ValueError(f"{label}: a constant sin/cos is folded before lowering")
        bits = RECIPROCAL_TWO_PI_BITS
        turns = b.dot(k.var(f"{self.prefix}turns[{label}]", "integer"),
                      [(a, int(round(2.0 ** bits / (2 * math.pi))))], q_x + bits)
        extra = max(0, 28 - q_x)             # 2 pi to 2^-(q_x + extra), a 32-bit constant
        r = b.dot(k.var(f"{self.prefix}reduced[{label}]", "state"),
                  [(a, 1 << extra), (turns, int(round(2 * math.pi * 2.0 ** (q_x + extra))), -1)],
                  extra)
        t = b.dot(k.var(f"{self.prefix}t[{label}]", "sine"),
                  [(r, int(round(2.0 ** bits * 2 / math.pi)))], q_x + bits - q_t)
        one = 1 << q_t                       # |t| <= 2; past 1, t -> sign(t) (2 - |t|)
        size = b.abs(k.var(f"{self.prefix}abs_t[{label}]", "sine"), t)
        far = k.flag(f"{self.prefix}far[{label}]", size, "gt", one)
        folded = b.dot(k.var(f"{self.prefix}fold[{label}]", "sine"),
                       [(mat.constant_var(2 * one, "sine"), 1), (size, 1, -1)])
        negative = k.flag(f"{self.prefix}negative[{label}]", t, "lt", 0)
        flipped = b.dot(k.var(f"{self.prefix}fold_neg[{label}]", "sine"), [(folded, 1, -1)])
        b.select(folded, negative, flipped, folded)
        b.select(t, far, folded, t)
        t2 = mat(product(t, t), f"{self.prefix}t2[{label}]", "sine")
        scaled = [c * (math.pi / 2) ** (2 * i + 1) for i, c in enumerate(SINE)]
        p: Sym = mat.constant_var(int(round(scaled[-1] * 2.0 ** q_t)), "sine")
        for c in reversed(scaled[:-1]):
            p = mat(sym(c) + product(t2, p), f"{self.prefix}poly[{label}]", "sine")
        return mat(product(t, p), f"{self.prefix}{label}", "model")


def model_peak(expressions, states, points) -> float:
    """The largest magnitude of the lowering's model-quantity intermediates over
    ``points`` (states as floats): each partial product of every monomial and each
    expression's value (a sin/cos is at most 1; its polynomial has a quantity of its
    own)."""
    import sympy

    peak = 1.0
    for expr in expressions:
        value = sympy.lambdify(states, expr, modules="math")
        chains = []
        for coefficient, factors in monomials(expr, states):
            for end in range(1, len(factors)):
                chains.append(sympy.lambdify(
                    states, coefficient * sympy.Mul(*factors[:end]), modules="math"))
        for x in points:
            args = [float(v) for v in x]
            peak = max(peak, abs(value(*args)), *(abs(c(*args)) for c in chains))
    return peak
