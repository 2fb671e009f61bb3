"""A state-space model lowered into the fixed-point program: the parts of the filter that
depend on the model (its prior f(x), the teacher's transition and the transition the
sensitivities are carried with), as forms of the program's symbols.

``lowering_for(model)`` picks the lowering of a model; the kernels see only this
interface. ``LinearLowering``: f(x) = F x with F constant. ``LorenzLowering``: the
paper's F(x) = I + sum_j (A(x) dt)^j / j! by Horner, the EKF's exact Jacobian, and
I + dt Jf(x) for the sensitivities.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from spikekal.models.fixedpoint.linalg import Sym, matmul, negate, product, sym
from spikekal.models.scenarios.models import (BETA, LORENZ_A0, LORENZ_B, RHO, SIGMA,
                                              TAYLOR_TERMS, LinearModel, LorenzModel)


class Lowering(ABC):
    """What the kernels ask of a model (``k`` is the program under construction).

    ``constant_transition`` is F when it does not depend on the state (the sensitivities
    are then updated in place where F's structure allows), else None."""

    constant_transition: np.ndarray | None = None

    @abstractmethod
    def prior(self, k, x, xh) -> None:
        """Spike-Kal's prior: xh = f(x)."""

    @abstractmethod
    def teacher_transition(self, k, x) -> tuple[list, list]:
        """(J, F): the teacher's covariance transition (F, or the EKF's Jacobian) and the
        matrix whose product with x is its prior."""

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


class LorenzLowering(Lowering):
    """The paper's Lorenz model, A(x) = A0 + x1 B discretised by TAYLOR_TERMS Taylor terms."""

    def __init__(self, model: LorenzModel):
        self.dt = model.dt

    def _m(self, k, x, j: int):
        """M / j = dt A(x) / j as symbols: constants, and -+dt x1 / j as variables."""
        dt = self.dt
        x1dt = k.mat(product(x[0], dt / j), f"dt_x1_over_{j}", "model")
        M: list[list[Sym]] = [[float(LORENZ_A0[r, c]) * dt / j for c in range(3)]
                              for r in range(3)]
        M[1][2] = k.mat(negate(sym(x1dt)), f"neg_dt_x1_over_{j}", "model")
        M[2][1] = x1dt
        return M

    def prior(self, k, x, xh) -> None:
        """Horner on vectors: v <- x + M v / j."""
        v = list(x)
        for j in range(TAYLOR_TERMS, 0, -1):
            forms = [sym(x[r]) + f for r, f in enumerate(k.mul_vec(self._m(k, x, j), v))]
            v = xh if j == 1 else k.mat.vector(forms, f"horner{j}", "state")
            if j == 1:
                for r, f in enumerate(forms):
                    k.mat.assign(f, xh[r])

    def teacher_transition(self, k, x):
        """(J, F(x)): F(x) and dF/dx1 by Horner on matrices, J = F + (dF/dx1 x) e1^T."""
        dt, mat = self.dt, k.mat
        eye: list[list[Sym]] = [[1.0 if r == c else 0.0 for c in range(3)] for r in range(3)]
        zero: list[list[Sym]] = [[0.0] * 3 for _ in range(3)]
        G, dG = eye, zero
        for j in range(TAYLOR_TERMS, 0, -1):
            M = self._m(k, x, j)
            dM = [[float(LORENZ_B[r, c]) * dt / j for c in range(3)] for r in range(3)]
            MG, dMG, MdG = matmul(M, G), matmul(dM, G), matmul(M, dG)
            G = mat.matrix([[sym(eye[r][c]) + MG[r][c] for c in range(3)] for r in range(3)],
                           f"G{j}", "model")
            dG = mat.matrix([[dMG[r][c] + MdG[r][c] for c in range(3)] for r in range(3)],
                            f"dG{j}", "model")
        J = [row[:] for row in G]
        for r, f in enumerate(k.mul_vec(dG, x)):
            J[r][0] = mat(sym(G[r][0]) + f, f"J[{r}][0]", "model")
        return J, G

    def sensitivity_transition(self, k, x):
        """I + dt Jf(x) at the posterior x."""
        dt, mat = self.dt, k.mat
        x1, x2, x3 = x
        dtx1 = mat(product(x1, dt), "js_dt_x1", "model")
        return [[1.0 - dt * SIGMA, dt * SIGMA, 0.0],
                [mat(sym(dt * RHO) + product(x3, -dt), "js_10", "model"), 1.0 - dt,
                 mat(negate(sym(dtx1)), "js_12", "model")],
                [mat(product(x2, dt), "js_20", "model"), dtx1, 1.0 - dt * BETA]]


def lowering_for(model) -> Lowering:
    """The lowering of a scenario's model, or a ValueError for a model the fixed point
    cannot lower."""
    if isinstance(model, LinearModel):
        return LinearLowering(model)
    if isinstance(model, LorenzModel):
        return LorenzLowering(model)
    raise ValueError(f"the fixed-point program cannot lower a {type(model).__name__}")
