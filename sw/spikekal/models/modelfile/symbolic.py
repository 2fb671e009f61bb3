"""The symbolic side of a nonlinear model file (SymPy): the Jacobians, derived once,
never typed by the user; the checks a file must pass to be compiled (every expression
the filters use lowered by the fixed point, h linear, A(x) x equal to dxdt, the
declared symmetry exact); and the states the transition depends on.

Constants stay symbols here, so a check holds for every value an option may give them.
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.models.modelfile.expressions import to_sympy

LOWERED_FUNCTIONS = ("sin", "cos")          # what the fixed point computes besides + - *


@dataclass
class Symbolic:
    """The SymPy expressions of a model (constants as symbols)."""

    states: tuple                    # the state symbols, in order
    constants: dict                  # name -> symbol
    transition: list                 # f (discrete) or dxdt (taylor), one per state
    A: list | None                   # taylor: A(x), rows
    jacobian: list                   # discrete: df/dx; taylor: d(A(x) x)/dx, rows
    H: list                          # dh/dx (constant), rows
    dependence: tuple[int, ...]      # the states the transition's Jacobian (taylor: A) uses


def analyse(model) -> Symbolic:
    """The symbolic checks and derivations of a nonlinear model file (a ModelFile)."""
    import sympy

    states = tuple(sympy.Symbol(s, real=True) for s in model.states)
    constants = {c: sympy.Symbol(c, real=True) for c in model.constants}
    names = dict(zip(model.states, states, strict=True)) | constants

    def sym(expression):
        return to_sympy(expression, names)

    A = None
    if model.kind == "linear":                  # only h to analyse
        transition, jacobian, used = [], sympy.zeros(len(states)), set()
    elif model.kind == "discrete":
        transition = [sym(e) for e in model.f]
        key = "f" if ("model", "f") in model.locations.lines else "dxdt"   # f from euler
        for i, e in enumerate(transition):
            _check_lowerable(model, ("model", key, i), e, states)
        jacobian = sympy.Matrix(transition).jacobian(states)
        used = set().union(*(e.free_symbols for e in jacobian)) & set(states)
    else:
        A = [[sym(e) for e in row] for row in model.matrices["A"]]
        for i, row in enumerate(A):
            for j, e in enumerate(row):
                _check_lowerable(model, ("model", "A", i, j), e, states)
        transition = [sym(e) for e in model.dxdt]
        product = sympy.Matrix(A) * sympy.Matrix(states)
        for i, (a, g) in enumerate(zip(product, transition, strict=True)):
            if sympy.expand(a - g) != 0:
                raise model.error(("model", "A", i), f"row {i} of A(x) x is "
                                                     f"{sympy.expand(a)}, not dxdt[{i}] = "
                                                     f"{sympy.expand(g)}")
        jacobian = sympy.Matrix(transition).jacobian(states)
        for i in range(len(states)):
            for j in range(len(states)):
                _check_lowerable(model, ("model", "dxdt", i), jacobian[i, j], states)
        used = set().union(*(e.free_symbols for row in A for e in row)) & set(states)
    H = _observation_matrix(model, states, sym)
    if model.symmetry is not None:
        _check_symmetry(model, states, transition, A, H)
    dependence = tuple(i for i, s in enumerate(states) if s in used)
    rows = [[jacobian[i, j] for j in range(len(states))] for i in range(len(states))]
    return Symbolic(states, constants, transition, A, rows, H, dependence)


def _observation_matrix(model, states, sym) -> list:
    """H = dh/dx, refused unless h is linear in the states (no constant term)."""
    import sympy

    if model.h is None:
        return [[sym(e) for e in row] for row in model.matrices["H"]]
    H = []
    for j, e in enumerate(model.h):
        expr = sym(e)
        row = [sympy.diff(expr, s) for s in states]
        rest = sympy.expand(expr - sum(c * s for c, s in zip(row, states, strict=True)))
        if any(c.has(*states) for c in row) or rest != 0:
            raise model.error(("model", "h", j), f"h must be linear in the states (H x, no "
                                                 f"constant): {expr} is not (the filters' "
                                                 "innovation and sensitivities take a constant"
                                                 " H)")
        H.append(row)
    return H


def _check_symmetry(model, states, transition, A, H) -> None:
    """f(S x) = S f(x) (taylor: A(S x) = S A(x) S) and H S = D H with D a sign per
    observation."""
    import sympy

    S = model.symmetry
    flip = {s: int(v) * s for s, v in zip(states, S, strict=True)}
    where = ("model", "symmetry")
    if A is None:
        for i, e in enumerate(transition):
            if sympy.expand(e.subs(flip, simultaneous=True) - int(S[i]) * e) != 0:
                raise model.error(where, f"f[{i}] is not symmetric under the flip: "
                                         f"f(S x)[{i}] != {int(S[i])} f[{i}](x)")
    else:
        for i, row in enumerate(A):
            for j, e in enumerate(row):
                if sympy.expand(e.subs(flip, simultaneous=True) - int(S[i] * S[j]) * e) != 0:
                    raise model.error(where, f"A[{i}][{j}] is not symmetric under the flip "
                                             "(A(S x) = S A(x) S)")
    for j, row in enumerate(H):
        signs = {S[k] for k, c in enumerate(row) if c != 0}
        if len(signs) > 1:
            raise model.error(where, f"observation {j} sees states the flip treats "
                                     "differently (H S must be D H)")


def _check_lowerable(model, where: tuple, expr, states) -> None:
    problem = lowering_problem(expr, states)
    if problem is not None:
        raise model.error(where, f"the fixed-point compiler cannot lower {problem}")


def lowering_problem(expr, states) -> str | None:
    """Why the fixed point cannot compute ``expr`` (None if it can): it lowers sums,
    products, non-negative integer powers and sin/cos of what it lowers; a constant
    part is folded, whatever it is."""
    import sympy

    if not expr.has(*states):
        return None
    if isinstance(expr, sympy.Symbol):
        return None
    if isinstance(expr, (sympy.Add, sympy.Mul)):
        for arg in expr.args:
            problem = lowering_problem(arg, states)
            if problem is not None:
                return problem
        return None
    if isinstance(expr, sympy.Pow):
        base, exponent = expr.args
        if exponent.has(*states):
            return f"{expr} (a state in an exponent)"
        if not (exponent.is_Integer and exponent >= 0):
            if exponent.is_negative:
                return f"{expr} (a division by a state expression, {base})"
            return f"{expr} (a fractional power of a state expression)"
        return lowering_problem(base, states)
    if isinstance(expr, (sympy.sin, sympy.cos)):
        return lowering_problem(expr.args[0], states)
    return f"{expr} ({type(expr).__name__.lower()} of a state expression; it lowers "\
           f"{', '.join(LOWERED_FUNCTIONS)}, sums, products and integer powers)"
