"""The filters' model of a model file at given constant values: a ``LinearModel``, an
``ExpressionModel`` or a ``TaylorModel`` (``spikekal.models.scenarios``)."""
from __future__ import annotations

import numpy as np

from spikekal.models.scenarios.models import LinearModel
from spikekal.models.scenarios.nonlinear import (ExpressionModel, ModelExpressions,
                                                 TaylorModel, Written)


def build_model(model, values: dict[str, float]):
    """The model of ``model`` (a ModelFile) with the constants at ``values``."""
    if model.kind == "linear":
        H = model.matrix("H", values) if "H" in model.matrices else _numeric_H(model, values)
        return LinearModel(model.matrix("F", values), H)
    sym = model.symbolic
    numbers = _substitution(sym, values)
    H = model.matrix("H", values) if "H" in model.matrices else _numeric_H(model, values)
    jacobian = [[e.subs(numbers) for e in row] for row in sym.jacobian]
    transition = [e.subs(numbers) for e in sym.transition]
    if model.kind == "discrete":
        written = Written(tuple(e.text for e in model.f), model.states, values)
        expressions = ModelExpressions(sym.states, transition, jacobian)
        return ExpressionModel(H, written, expressions, sym.dependence, model.symmetry)
    import sympy

    A = [[e.subs(numbers) for e in row] for row in sym.A]
    dA = {k: [[sympy.diff(e, sym.states[k]) for e in row] for row in A]
          for k in sym.dependence}
    written = Written(tuple(e.text for row in model.matrices["A"] for e in row),
                      model.states, values)
    expressions = ModelExpressions(sym.states, transition, jacobian, A, dA)
    return TaylorModel(H, values["dt"], model.taylor_terms, written, expressions,
                       model.symmetry)


def _substitution(sym, values) -> dict:
    import sympy

    return {symbol: sympy.Float(values[name], 53) for name, symbol in sym.constants.items()}


def _numeric_H(model, values) -> np.ndarray:
    numbers = _substitution(model.symbolic, values)
    return np.array([[float(e.subs(numbers)) for e in row] for row in model.symbolic.H])
