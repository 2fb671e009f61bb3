"""The nonlinear models a model file describes (``spikekal.models.modelfile``), as the
filters use them: a prior mean f(x), its Jacobian for the EKF, the transition the
gain sensitivities are carried with, and a constant H.

``ExpressionModel``: x_t = f(x_t-1) with f given as expressions (the Jacobian derived
by SymPy). ``TaylorModel``: dx/dt = A(x) x discretised by the truncated matrix
exponential, f(x) = F(x) x, F(x) = I + sum_{j<=terms} (A(x) dt)^j / j! (the paper's
Lorenz model), whose sensitivities are carried with I + dt J_g(x), J_g the Jacobian
of the vector field.

Each holds its expressions (``symbolic``: SymPy, the constants' values substituted) for
the fixed-point lowering (``spikekal.models.fixedpoint.kernels.lowering``) and
evaluates them in Python floats; the compiled functions are made on first use, so a
model pickles (a process pool sends scenarios back).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class ModelExpressions:
    """A model's expressions in SymPy, constants substituted by their values."""

    states: tuple                    # the state symbols
    transition: list                 # f(x) (ExpressionModel) or the vector field (Taylor)
    jacobian: list                   # rows of df/dx, or of the vector field's Jacobian
    A: list | None = None            # TaylorModel: A(x), rows
    dA: dict | None = None           # TaylorModel: state index -> dA/dx_k, rows


@dataclass
class Written:
    """Expressions as the file writes them, evaluated in Python floats as written (the
    simulation and the float filters): their texts over the state and the constants,
    and the constants' values."""

    texts: tuple[str, ...]
    states: tuple[str, ...]
    constants: dict[str, float]

    def function(self):
        """A function of the state returning the expressions' values (a tuple)."""
        from spikekal.models.modelfile.expressions import Expression, compile_functions

        compiled = compile_functions([Expression(t, frozenset()) for t in self.texts],
                                     list(self.states) + list(self.constants))
        values = tuple(self.constants.values())
        return lambda *x: compiled(*x, *values)


class _Functions:
    """SymPy expressions compiled to Python-float functions of the state, on first use."""

    symbolic: ModelExpressions

    def __init__(self):
        self._compiled: dict = {}

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_compiled"] = {}
        return state

    def _written(self, key: str, written: Written):
        if key not in self._compiled:
            self._compiled[key] = written.function()
        return self._compiled[key]

    def _function(self, key: str, rows):
        if key not in self._compiled:
            import sympy

            self._compiled[key] = sympy.lambdify(self.symbolic.states, rows, modules="math")
        return self._compiled[key]

    def _matrix(self, key: str, rows, x) -> np.ndarray:
        return np.array(self._function(key, rows)(*(float(v) for v in x)), dtype=float)


class ExpressionModel(_Functions):
    """x_t = f(x_t-1) + w, y_t = H x_t + v; f from the file, its Jacobian from SymPy.

    f is evaluated as the file writes it (Python floats: the simulation's and the
    filters' prior); the gain sensitivities are carried with the exact Jacobian."""

    def __init__(self, H, f: Written, symbolic: ModelExpressions, dependence, symmetry):
        super().__init__()
        self.H = np.asarray(H, dtype=float)
        self.m, self.n = self.H.shape
        self.written_f = f
        self.symbolic = symbolic
        self.state_dependence = tuple(dependence)
        self.sign_symmetry = symmetry

    def f(self, x: np.ndarray) -> np.ndarray:
        """Prior mean f(x), as the file writes it."""
        return np.array(self._written("f", self.written_f)(*(float(v) for v in x)),
                        dtype=float)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self._matrix("jacobian", self.symbolic.jacobian, x)

    def sensitivity_jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.jacobian(x)

    # MACs of the kernels as the fixed point lowers them (spikekal.analysis.opcount)
    def prior_cost(self) -> int:
        return sum(expression_macs(e, self.symbolic.states) for e in self.symbolic.transition)

    def jacobian_cost(self) -> int:
        return self.prior_cost() + self.sensitivity_jacobian_cost()

    def sensitivity_jacobian_cost(self) -> int:
        return sum(expression_macs(e, self.symbolic.states)
                   for row in self.symbolic.jacobian for e in row)


class TaylorModel(_Functions):
    """dx/dt = A(x) x, f(x) = F(x) x with F(x) = I + sum_{j=1..terms} (A(x) dt)^j / j!.

    ``state_dependence`` are the states A depends on (the network's inputs)."""

    def __init__(self, H, dt: float, terms: int, A: Written, symbolic: ModelExpressions,
                 symmetry):
        super().__init__()
        self.H = np.asarray(H, dtype=float)
        self.m, self.n = self.H.shape
        self.dt, self.terms = dt, terms
        self.written_A = A                           # A(x) row by row, as the file writes it
        self.symbolic = symbolic
        self.state_dependence = tuple(sorted(symbolic.dA or {}))
        self.sign_symmetry = symmetry
        self._inv_factorial = [1.0 / math.factorial(j) for j in range(terms + 1)]

    def A(self, x: np.ndarray) -> np.ndarray:
        """A(x), as the file writes it."""
        flat = self._written("A", self.written_A)(*(float(v) for v in x))
        return np.array(flat, dtype=float).reshape(self.n, self.n)

    def transition(self, x: np.ndarray) -> np.ndarray:
        """F(x), the truncated matrix exponential of A(x) dt (Horner form)."""
        M = self.A(x) * self.dt
        eye = np.eye(self.n)
        F = eye
        for j in range(self.terms, 0, -1):
            F = eye + (M @ F) / j
        return F

    def f(self, x: np.ndarray) -> np.ndarray:
        """Prior mean F(x) x."""
        return self.transition(x) @ x

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d[F(x) x]/dx = F(x) + sum_k (dF/dx_k x) e_k^T over the states A depends on."""
        M = self.A(x) * self.dt
        n = self.n
        F = np.eye(n)
        power = np.eye(n)                                   # M^j
        dM = {k: self._matrix(f"dA{k}", rows, x) * self.dt
              for k, rows in (self.symbolic.dA or {}).items()}
        dF = {k: np.zeros((n, n)) for k in dM}
        dpower = {k: np.zeros((n, n)) for k in dM}          # d(M^j)/dx_k
        for j in range(1, self.terms + 1):
            for k in dM:
                dpower[k] = dpower[k] @ M + power @ dM[k]
            power = power @ M
            F += power * self._inv_factorial[j]
            for k in dM:
                dF[k] += dpower[k] * self._inv_factorial[j]
        for k in dM:
            F[:, k] += dF[k] @ x
        return F

    def sensitivity_jacobian(self, x: np.ndarray) -> np.ndarray:
        """I + dt J_g(x), J_g the Jacobian of the vector field: the first-order transition
        the gain sensitivities are carried with (docs/decisions.md)."""
        return np.eye(self.n) + self.dt * self._matrix("jacobian", self.symbolic.jacobian, x)

    # MACs of the kernels as the fixed point lowers them (spikekal.analysis.opcount).
    def _pattern(self):
        import sympy

        A = self.symbolic.A or []
        nonzero = sum(1 for row in A for e in row if e != 0)
        parts = {_unsigned(_variable_part(e, self.symbolic.states)) for row in A for e in row}
        parts.discard(sympy.Integer(0))
        dnz = {k: sum(1 for row in rows for e in row if e != 0)
               for k, rows in (self.symbolic.dA or {}).items()}
        return nonzero, len(parts), dnz

    def prior_cost(self) -> int:
        """f(x) by Horner on vectors, v <- x + (M v) / j: per term M v and the variable
        entries of A(x) dt / j."""
        nonzero, variable, _ = self._pattern()
        return self.terms * (nonzero + variable) + 1

    def jacobian_cost(self) -> int:
        """The EKF's F(x) and each dF/dx_k by Horner on matrices, dF x, and F(x) x."""
        nonzero, _, dnz = self._pattern()
        n = self.n
        per_term = nonzero * n + sum(d * n + nonzero * n for d in dnz.values())
        return self.terms * per_term + n * n * len(dnz) + n * n

    def sensitivity_jacobian_cost(self) -> int:
        """The variable entries of dt J_g(x), each one product."""
        import sympy

        parts = {_variable_part(e, self.symbolic.states)
                 for row in self.symbolic.jacobian for e in row}
        parts = {_unsigned(p) for p in parts}
        return len(parts - {sympy.Integer(0)})


def _variable_part(expr, states):
    """The state-dependent part of an expression (0 if it has none)."""
    import sympy

    expr = sympy.expand(expr)
    terms = expr.args if isinstance(expr, sympy.Add) else (expr,)
    return sympy.Add(*(t for t in terms if t.has(*states)))


def _unsigned(expr):
    """An expression up to its sign (the fixed point shares e and -e)."""
    return -expr if expr.could_extract_minus_sign() else expr


def expression_macs(expr, states) -> int:
    """Multiplies of an expression as the fixed point lowers it: one per product in each
    monomial of its expansion (a coefficient other than +-1 counts one), and the
    polynomial of each sin/cos (``spikekal.models.fixedpoint.kernels.expressions``)."""
    import sympy

    from spikekal.models.fixedpoint.kernels.expressions import SINE_MACS

    expr = sympy.expand(expr)
    if not expr.has(*states):
        return 0
    total = 0
    atoms = {a for a in expr.atoms(sympy.sin, sympy.cos) if a.has(*states)}
    total += SINE_MACS * len(atoms)
    for term in (expr.args if isinstance(expr, sympy.Add) else (expr,)):
        if not term.has(*states):
            continue
        coefficient, factors = term.as_coeff_mul()
        degree = 0
        for factor in factors:
            base, exponent = factor.as_base_exp()
            degree += int(exponent) if base.has(*states) and exponent.is_Integer else 1
        total += max(degree - 1, 0) + (0 if abs(coefficient) == 1 else 1)
    return total
