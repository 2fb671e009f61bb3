"""A state-space model lowered into the fixed-point program: the parts of the filter that
depend on the model (its prior f(x), the teacher's transition and prior, and the
transition the sensitivities are carried with), as forms of the program's symbols.

``lowering_for(model)`` picks the lowering of a model; the kernels see only this
interface. ``LinearLowering``: f(x) = F x with F constant. ``TaylorLowering``: dx/dt =
A(x) x discretised as F(x) = I + sum_j (A(x) dt)^j / j! by Horner, the EKF's exact
Jacobian, and I + dt J_g(x) for the sensitivities (the paper's Lorenz model is one).
``ExpressionLowering``: f(x) given as expressions, its SymPy Jacobian for the EKF and
the sensitivities. The expressions are written by ``kernels.expressions``: constant
parts folded, products with zero dropped, a factor of one an addition.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from spikekal.models.fixedpoint.kernels.expressions import ExpressionWriter
from spikekal.models.fixedpoint.linalg import Form, Sym, matmul, negate, sym
from spikekal.models.scenarios.models import LinearModel
from spikekal.models.scenarios.nonlinear import ExpressionModel, TaylorModel


class Lowering(ABC):
    """What the kernels ask of a model (``k`` is the program under construction).

    ``constant_transition`` is F when it does not depend on the state (the sensitivities
    are then updated in place where F's structure allows), else None."""

    constant_transition: np.ndarray | None = None

    @abstractmethod
    def prior(self, k, x, xh) -> None:
        """Spike-Kal's prior: xh = f(x)."""

    def teacher_prior(self, k, x, xh) -> list:
        """The teacher's prior xh = f(x); returns its covariance transition J (F, or the
        EKF's Jacobian at x)."""
        J, F = self.teacher_transition(k, x)
        for i, f in enumerate(k.mul_vec(F, x)):
            k.mat.assign(f, xh[i])
        return J

    def teacher_transition(self, k, x) -> tuple[list, list]:
        """(J, F): the teacher's covariance transition and the matrix whose product with
        x is its prior (a lowering whose prior is such a product)."""
        raise NotImplementedError

    @abstractmethod
    def sensitivity_transition(self, k, x) -> list:
        """J_s: the transition the gain sensitivities are carried with, at the posterior x."""


def _constant(F) -> list[list[Sym]]:
    return [[float(v) for v in row] for row in np.asarray(F, dtype=float)]


class LinearLowering(Lowering):
    """f(x) = F x, F constant: the teacher's J, the prior and J_s are all F."""

    def __init__(self, model: LinearModel):
        self.F = _constant(model.F)
        self.constant_transition = np.asarray(model.F, dtype=float)

    def prior(self, k, x, xh) -> None:
        for i, f in enumerate(k.mul_vec(self.F, x)):
            k.mat.assign(f, xh[i])

    def teacher_transition(self, k, x):
        return self.F, self.F

    def sensitivity_transition(self, k, x):
        return self.F


def _split(expr, states):
    """(constant part as a float, state-dependent part) of an expression."""
    import sympy

    constant, variable = sympy.expand(expr).as_independent(*states, as_Add=True)
    return float(constant), variable


def _unsigned(expr):
    """(expression up to its sign, the sign)."""
    return (-expr, -1) if expr.could_extract_minus_sign() else (expr, 1)


def _label(u, fallback: str) -> str:
    import sympy

    return str(u).lower() if isinstance(u, sympy.Symbol) else fallback


def _scaled(writer: ExpressionWriter, expr, scale: float, quantity: str) -> Form:
    """The form of ``scale`` x ``expr``: the scale applied to the form's coefficients
    (one rounding, as scale x a state), or inside the products where it has them."""
    import sympy

    form = writer.form(expr, quantity)
    if not form.quad:
        return form.scaled(scale)
    return writer.form(sympy.Float(scale, 53) * expr, quantity)


class TaylorLowering(Lowering):
    """dx/dt = A(x) x, F(x) = I + sum_{j<=terms} (A(x) dt)^j / j! by Horner: the prior on
    vectors, F(x) and each dF/dx_k on matrices for the EKF, I + dt J_g(x) for J_s."""

    def __init__(self, model: TaylorModel):
        sym_ = model.symbolic
        self.dt, self.terms, self.n = model.dt, model.terms, model.n
        self.states = sym_.states
        self.A = sym_.A
        self.dA = sym_.dA or {}
        self.Jg = sym_.jacobian

    def _scaled_matrix(self, k, writer, rows, j: int, names: str):
        """dt / j x a matrix of expressions: constant entries folded (c dt / j), each
        distinct variable part (up to its sign) materialized once in the model quantity."""
        n, dt = self.n, self.dt
        out: list[list[Sym]] = [[0.0] * n for _ in range(n)]
        shared: dict = {}
        for r in range(n):
            for c in range(n):
                constant, variable = _split(rows[r][c], self.states)
                if variable == 0:
                    out[r][c] = constant * dt / j
                    continue
                u, sign = _unsigned(variable)
                label = _label(u, f"a{r}{c}")
                if u not in shared:
                    shared[u] = k.mat(_scaled(writer, u, dt / j, "model"),
                                      f"{names}_{label}_over_{j}", "model")
                f = sym(shared[u]) if sign > 0 else negate(sym(shared[u]))
                if constant:
                    f = sym(constant * dt / j) + f
                name = (f"neg_{names}_{label}_over_{j}" if sign < 0 and not constant
                        else f"{names}[{r}][{c}]_over_{j}")
                out[r][c] = k.mat(f, name, "model")
        return out

    def _m(self, k, writer, j: int):
        """M / j = dt A(x) / j as symbols."""
        return self._scaled_matrix(k, writer, self.A, j, "dt")

    def prior(self, k, x, xh) -> None:
        """Horner on vectors: v <- x + M v / j."""
        writer = ExpressionWriter(k, self.states, x, "prior_")
        v = list(x)
        for j in range(self.terms, 0, -1):
            forms = [sym(x[r]) + f for r, f in enumerate(k.mul_vec(self._m(k, writer, j), v))]
            v = xh if j == 1 else k.mat.vector(forms, f"horner{j}", "state")
            if j == 1:
                for r, f in enumerate(forms):
                    k.mat.assign(f, xh[r])

    def teacher_transition(self, k, x):
        """(J, F(x)): F(x) and each dF/dx_k by Horner on matrices, J = F + sum_k (dF/dx_k
        x) e_k^T over the states A depends on."""
        n, mat = self.n, k.mat
        writer = ExpressionWriter(k, self.states, x, "ekf_")
        eye: list[list[Sym]] = [[1.0 if r == c else 0.0 for c in range(n)] for r in range(n)]
        zero: list[list[Sym]] = [[0.0] * n for _ in range(n)]
        G = eye
        dG = dict.fromkeys(self.dA, zero)
        one = len(self.dA) == 1
        for j in range(self.terms, 0, -1):
            M = self._m(k, writer, j)
            dM = {s: self._scaled_matrix(k, writer, rows, j, f"ddt{s}")
                  for s, rows in self.dA.items()}
            MG = matmul(M, G)
            products = {s: (matmul(dM[s], G), matmul(M, dG[s])) for s in self.dA}
            G = mat.matrix([[sym(eye[r][c]) + MG[r][c] for c in range(n)] for r in range(n)],
                           f"G{j}", "model")
            for s, (dMG, MdG) in products.items():
                dG[s] = mat.matrix([[dMG[r][c] + MdG[r][c] for c in range(n)]
                                    for r in range(n)], f"dG{j}" if one else f"dG{j}_{s}",
                                   "model")
        J = [row[:] for row in G]
        for s in self.dA:
            for r, f in enumerate(k.mul_vec(dG[s], x)):
                J[r][s] = mat(sym(G[r][s]) + f, f"J[{r}][{s}]", "model")
        return J, G

    def sensitivity_transition(self, k, x):
        """I + dt J_g(x) at the posterior x: a variable part shared by several entries
        (up to its sign) is materialized once."""
        n, dt, mat = self.n, self.dt, k.mat
        writer = ExpressionWriter(k, self.states, x, "js_")
        parts = [[_split(self.Jg[r][c], self.states) for c in range(n)] for r in range(n)]
        uses: dict = {}
        for row in parts:
            for _, variable in row:
                if variable != 0:
                    u = _unsigned(variable)[0]
                    uses[u] = uses.get(u, 0) + 1
        shared = {u: mat(_scaled(writer, u, dt, "model"), f"js_dt_{_label(u, 'g')}", "model")
                  for u, count in uses.items() if count > 1}
        out: list[list[Sym]] = [[0.0] * n for _ in range(n)]
        for r in range(n):
            for c in range(n):
                constant, variable = parts[r][c]
                base = (1.0 if r == c else 0.0) + dt * constant
                if variable == 0:
                    out[r][c] = base
                    continue
                u, sign = _unsigned(variable)
                if u in shared:
                    f = sym(shared[u]) if sign > 0 else negate(sym(shared[u]))
                else:
                    f = _scaled(writer, variable, dt, "model")
                out[r][c] = mat(sym(base) + f if base else f, f"js_{r}{c}", "model")
        return out


class ExpressionLowering(Lowering):
    """f(x) given as expressions: the prior, the EKF's Jacobian df/dx (SymPy) at x, and
    the same Jacobian at the posterior for the sensitivities."""

    def __init__(self, model: ExpressionModel):
        self.states = model.symbolic.states
        self.f = model.symbolic.transition
        self.J = model.symbolic.jacobian

    def prior(self, k, x, xh) -> None:
        writer = ExpressionWriter(k, self.states, x, "prior_")
        for i, e in enumerate(self.f):
            k.mat.assign(writer.form(e, "state"), xh[i])

    def _jacobian(self, k, writer) -> list:
        return [[writer.value(e, f"J[{r}][{c}]", "model") for c, e in enumerate(row)]
                for r, row in enumerate(self.J)]

    def teacher_prior(self, k, x, xh) -> list:
        writer = ExpressionWriter(k, self.states, x, "ekf_")
        J = self._jacobian(k, writer)
        for i, e in enumerate(self.f):
            k.mat.assign(writer.form(e, "state"), xh[i])
        return J

    def sensitivity_transition(self, k, x):
        return self._jacobian(k, ExpressionWriter(k, self.states, x, "js_"))


def lowering_for(model) -> Lowering:
    """The lowering of a scenario's model, or a ValueError for a model the fixed point
    cannot lower."""
    if isinstance(model, LinearModel):
        return LinearLowering(model)
    if isinstance(model, TaylorModel):
        return TaylorLowering(model)
    if isinstance(model, ExpressionModel):
        return ExpressionLowering(model)
    raise ValueError(f"the fixed-point program cannot lower a {type(model).__name__}")
