"""Expressions lowered into the fixed-point program (kernels.expressions): a program that
reads x from its observation rows and writes the lowered expression, run by the golden
executor over many x, against the expression in floats."""
import math

import numpy as np
import pytest
import sympy

from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.builder import Builder
from spikekal.models.fixedpoint.executor import execute
from spikekal.models.fixedpoint.kernels.expressions import SINE, ExpressionWriter, monomials
from spikekal.models.fixedpoint.kernels.formats import quantities, to_fixed
from spikekal.models.fixedpoint.linalg import Materializer
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel

Q_X, Q_F = 20, 24


class Program:
    """The part of the kernels an ExpressionWriter uses, over a bare program."""

    def __init__(self, inputs: int):
        cfg = NetworkConfig(n_state=max(inputs, 1), n_obs=inputs, q_x=Q_X, q_f=Q_F)
        self.p = ir.IntProgram(quantities=quantities(cfg), config=cfg)
        self.b = Builder(self.p)
        self.mat = Materializer(self.b)

    def var(self, name, quantity, value=0):
        return self.b.var(name, quantity, value)

    def flag(self, name, a, relation, b):
        return self.b.compare(self.var(name, "integer"), a, relation, b)


def lowered(expr, symbols, points):
    """The lowered ``expr`` (model quantity) at each row of ``points``, as floats."""
    k = Program(len(symbols))
    with k.b.block(k.p.step):
        x = [k.var(f"x[{i}]", "state") for i in range(len(symbols))]
        k.b.load_obs(x, k.var("missing", "integer"))
        k.b.emit(ExpressionWriter(k, symbols, x, "t_").value(expr, "out", "model"))
    k.p.obs = [[to_fixed(v, Q_X, "x") for v in row] for row in points]
    _, ctx = execute(k.p, NFUModel(NFUConfig()))
    assert not ctx.stats.saturations
    return np.array(ctx.out) / 2.0 ** Q_F


def test_the_sine_polynomial_is_within_4e9_on_its_interval():
    u = np.linspace(-math.pi / 2, math.pi / 2, 10001)
    t = u / (math.pi / 2)
    p = sum(c * (math.pi / 2) ** (2 * i + 1) * t ** (2 * i + 1) for i, c in enumerate(SINE))
    assert np.abs(p - np.sin(u)).max() < 4e-9


@pytest.mark.parametrize("function", [sympy.sin, sympy.cos])
def test_sin_and_cos_over_many_turns(function):
    x = sympy.Symbol("x", real=True)
    angles = np.concatenate([np.linspace(-40.0, 40.0, 2001), [0.0, math.pi / 2, -math.pi,
                                                              math.pi, 1e-6]])
    got = lowered(function(x), (x,), angles[:, None])
    want = np.sin(angles) if function is sympy.sin else np.cos(angles)
    # the angle is read to 2^-21 (the state's format: the error of sin is as large), the
    # reduced angle rounded to 2^-21, the rest to 2^-25 and finer: 1.5 units of 2^-20
    np.testing.assert_allclose(got, want, atol=1.5 * 2.0 ** -Q_X, rtol=0)


def test_a_polynomial_with_products_sin_and_a_constant():
    x, y = sympy.symbols("x y", real=True)
    expr = 0.5 - 1.25 * x * y ** 2 + 0.01 * x + 3 * sympy.sin(x) * y + sympy.cos(y) ** 2
    rng = np.random.default_rng(3)
    points = rng.uniform(-2, 2, (300, 2))
    f = sympy.lambdify((x, y), expr)
    np.testing.assert_allclose(lowered(expr, (x, y), points), [f(*p) for p in points],
                               atol=2e-5)


def test_monomials_list_the_sines_before_the_states():
    x, y = sympy.symbols("x y", real=True)
    terms = monomials(2 * x * sympy.sin(y) + x ** 2 - 3, (x, y))
    assert sorted(terms, key=str) == sorted([(2.0, [sympy.sin(y), x]), (1.0, [x, x]),
                                             (-3.0, [])], key=str)
