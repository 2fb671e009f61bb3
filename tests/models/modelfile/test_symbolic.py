"""The Jacobians SymPy derives from a model file, against central finite differences of
the model's own f(x), and the expressions the fixed point refuses."""
import numpy as np
import pytest
import sympy

from spikekal.models.modelfile.build import build_model
from spikekal.models.modelfile.reader import parse_model, read_model
from spikekal.models.modelfile.symbolic import lowering_problem
from spikekal.models.scenarios import builtin_model
from tests.support.paths import EXAMPLES

# a polynomial model with cross terms, sin and cos (nothing physical)
MIXED = """\
[constants]
a = 0.7
[model]
states = ["u", "w", "z"]
observations = ["y"]
dt = 0.05
f = ["u + dt * (w * z - a * u ** 3)", "w + dt * sin(u - z) * w", "z + dt * cos(2 * w) ** 2"]
h = ["u - z"]
Q = { diagonal = [0.01, 0.01, 0.01] }
R = [[0.1]]
x0 = [0.3, -0.2, 0.5]
P0 = { diagonal = [1, 1, 1] }
"""


def finite_differences(f, x, h=1e-6):
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


@pytest.mark.parametrize("source", ["mixed", "pendulum"])       # lorenz: tests/models/filters
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_jacobian_is_the_derivative_of_f(source, seed):
    model = (parse_model(MIXED, "mixed.toml") if source == "mixed"
             else read_model(EXAMPLES / "pendulum.toml"))
    plant = build_model(model, model.values())
    x = np.random.default_rng(seed).uniform(-2, 2, model.n)
    np.testing.assert_allclose(plant.jacobian(x), finite_differences(plant.f, x),
                               rtol=1e-6, atol=1e-8, err_msg=f"{source} seed {seed}")


def test_the_lorenz_sensitivity_transition_is_first_order_in_dt():
    # I + dt J_g(x), J_g the Jacobian of the vector field dx/dt, by finite differences
    model = builtin_model("lorenz")
    values = model.values()
    plant = build_model(model, values)
    sigma, rho, beta = values["sigma"], values["rho"], values["beta"]

    def field(x):
        return np.array([sigma * (x[1] - x[0]), x[0] * (rho - x[2]) - x[1],
                         x[0] * x[1] - beta * x[2]])
    x = np.array([3.0, -4.0, 20.0])
    np.testing.assert_allclose(plant.sensitivity_jacobian(x),
                               np.eye(3) + 0.01 * finite_differences(field, x), rtol=1e-7)


def test_h_is_read_as_its_matrix_and_the_network_inputs_follow_the_jacobian():
    model = parse_model(MIXED, "mixed.toml")
    plant = build_model(model, model.values())
    np.testing.assert_array_equal(plant.H, [[1.0, 0.0, -1.0]])
    assert plant.state_dependence == (0, 1, 2)        # every state enters df/dx
    pendulum = build_model(read_model(EXAMPLES / "pendulum.toml"),
                           read_model(EXAMPLES / "pendulum.toml").values())
    assert pendulum.state_dependence == (0,)          # cos(theta) only


@pytest.mark.parametrize("expr, problem", [
    ("x * y + 3 * x ** 4 - sin(x * y)", None),
    ("cos(x) ** 2 + exp(2)", None),                   # a constant part is folded
    ("1 / x", "division by a state expression"),
    ("y / (1 + x ** 2)", "division by a state expression"),
    ("x ** 0.5", "fractional power"),
    ("2 ** x", "a state in an exponent"),
    ("exp(x)", "exp of a state expression"),
    ("abs(x)", "abs of a state expression"),
    ("tan(x)", "tan of a state expression"),
])
def test_what_the_fixed_point_lowers(expr, problem):
    x, y = sympy.symbols("x y", real=True)
    found = lowering_problem(sympy.sympify(expr, locals={"x": x, "y": y}), (x, y))
    assert (found is None) if problem is None else (problem in found), found
