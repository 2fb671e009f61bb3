"""Model files: a good file read as written (values in Python floats, as the code it
replaces computed them), every bad one refused with its line, key and reason."""
import math

import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.models.modelfile.expressions import ExpressionError, evaluate, parse
from spikekal.models.modelfile.locations import Locations
from spikekal.models.modelfile.reader import parse_model

# a constant-velocity axis, line by line (the bad files below change one line)
GOOD = """\
name = "cv1"
[constants]
q = 1.5
r = 0.5
[model]
states = ["x", "v"]
observations = ["y"]
dt = 0.01
F = [[1, "dt"],
     [0, 1]]
H = [[1, 0]]
Q = [["q ** 2 * dt ** 3 / 3", "q ** 2 * dt ** 2 / 2"],
     ["q ** 2 * dt ** 2 / 2", "q ** 2 * dt"]]
R = [["r ** 2"]]
x0 = [0, 0]
P0 = { diagonal = [1, 1] }
[simulation]
steps = 50
"""


def bad(line: int, new: str) -> str:
    """GOOD with its line ``line`` (1-based) replaced by ``new`` (several lines allowed)."""
    lines = GOOD.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"


def test_a_good_file_reads_as_written():
    model = parse_model(GOOD, "cv1.toml")
    values = model.values()
    assert (model.name, model.states, model.observations, model.kind) == \
        ("cv1", ("x", "v"), ("y",), "linear")
    np.testing.assert_array_equal(model.matrix("F", values), [[1, 0.01], [0, 1]])
    # as Python computes q**2 * dt**3 / 3: left to right, in floats
    assert model.matrix("Q", values)[0, 0] == 1.5 ** 2 * 0.01 ** 3 / 3
    assert model.settings["steps"] == 50 and model.settings["q_mismatch"] == 1.0


@pytest.mark.parametrize("text, where, reason", [
    (GOOD.replace('F = [[1, "dt"],\n     [0, 1]]', 'F = [[1, "dt"]]'), "9: model.F",
     "has 1 rows, expected 2 (one per state)"),
    (bad(11, "H = [[1, 0, 0]]"), "11: model.H[0]", "has 3 entries, expected 2"),
    (bad(10, '     [0, "dtt"]]'), "10: model.F[1][1]", "unknown symbol 'dtt'"),
    (bad(14, 'R = [["-r ** 2"]]'), "14: model.R", "is not positive definite"),
    (bad(13, '     ["q ** 2 * dt ** 2", "q ** 2 * dt"]]'), "12: model.Q",
     "is not symmetric"),
    (bad(12, 'Q = [["q ** 2 * dt ** 3 / 3", "q ** 2 * dt ** 2 / 2"],'.replace("/ 3", "/ 3 * 0")),
     "12: model.Q", "is not positive definite"),
    (bad(6, 'states = ["x", "x"]'), "6: model.states[1]", "'x' appears twice"),
    (bad(18, "steps = 1"), "18: simulation.steps", "must be an integer in [2, 10000000]"),
    (bad(18, "stpes = 50"), "18: simulation.stpes", "unknown key"),
    (bad(4, 'r = "sqrt(-1)"'), "4: constants.r", "cannot be evaluated"),
    (bad(3, 'q = "r.real"'), "3: constants.q", "Attribute is not allowed"),
    (bad(3, 'q = "os.system(1)"'), "3: constants.q", "unknown function 'os.system'"),
    (bad(3, 'q = "2 ^ 3"'), "3: constants.q", "use ** for a power"),
    (bad(15, "x0 = [0]"), "15: model.x0", "has 1 entries, expected 2 (one per state)"),
    (bad(9, 'f = ["x + dt * v / x", "v"]\nh = ["x"]').replace("H = [[1, 0]]\n", "")
     .replace('     [0, 1]]\n', ""), "9: model.f[0]",
     "cannot lower 1/x (a division by a state expression, x)"),
    (bad(9, 'f = ["x + dt * sqrt(v)", "v"]').replace('     [0, 1]]\n', ""), "9: model.f[0]",
     "cannot lower sqrt(v) (a fractional power of a state expression)"),
    (bad(9, 'f = ["x + dt * exp(v)", "v"]').replace('     [0, 1]]\n', ""), "9: model.f[0]",
     "cannot lower exp(v)"),
    (bad(11, 'h = ["x ** 2"]'), "11: model.h[0]", "h must be linear in the states"),
    (bad(5, "[modle]"), "5: modle", "unknown key"),
    (bad(16, "P0 = { diagonal = [1, 1] }\nsymmetry = [-1]"), "17: model.symmetry",
     "must be 2 signs"),
    (bad(18, 'steps = 50\ntruth = "rk4"'), "19: simulation.truth",
     "rk4 integrates dxdt, which [model] does not give"),
    (bad(18, "steps = 50\n[network]\nk_pem_mu = 99"), "20: network.k_pem_mu",
     "config field k_pem_mu must be an integer in [0, 15]"),
    (bad(18, "steps = 50\n[network]\ngain_elements = 3"), "20: network.gain_elements",
     "not a field of the network configuration that a model may set"),
    (bad(18, "steps = 50\n[network]\nlag_prior = 2.0"), "20: network.lag_prior",
     "an evidence-input setting, which only the float model implements"),
])
def test_a_bad_file_names_its_line_key_and_reason(text, where, reason):
    with pytest.raises(UserError) as info:
        parse_model(text, "bad.toml")
    message = str(info.value)
    assert message.startswith(f"bad.toml:{where}: "), message
    assert reason in message and "\n" not in message, message


def test_not_toml_names_the_line():
    with pytest.raises(UserError, match=r"^bad.toml: not a TOML file: Unclosed array .at line 4"):
        parse_model("a = 1\n[model]\nstates = [1,\n 2 3]\n", "bad.toml")


def test_a_taylor_matrix_must_give_the_vector_field():
    text = GOOD.replace('F = [[1, "dt"],\n     [0, 1]]',
                        'dxdt = ["v", "-x"]\ndiscretisation = "taylor"\n'
                        'A = [[0, 1],\n     [-1, 1]]')
    with pytest.raises(UserError) as info:
        parse_model(text, "bad.toml")
    assert str(info.value) == ("bad.toml:12: model.A[1]: row 1 of A(x) x is v - x, not "
                               "dxdt[1] = -x")


def test_a_declared_symmetry_is_checked():
    text = GOOD.replace('F = [[1, "dt"],\n     [0, 1]]',
                        'f = ["x + dt * v", "v - dt * x ** 2"]').replace(
        "P0 = { diagonal = [1, 1] }", "P0 = { diagonal = [1, 1] }\nsymmetry = [-1, -1]")
    with pytest.raises(UserError, match=r"model\.symmetry: f\[1\] is not symmetric under the"):
        parse_model(text, "bad.toml")


def test_locations_of_keys_elements_and_inline_tables():
    text = ('a = 1\n'
            '[t]\n'
            'm = [[1, 2],\n'
            '     [3, "x, ]"]]   # a comment, ] and a quote " inside\n'
            'i = { d = [5,\n'
            '           6] }\n'
            '"quoted.key" = 2\n')
    lines = Locations(text)
    assert lines.line(("a",)) == 1 and lines.line(("t",)) == 2
    assert lines.line(("t", "m", 0, 1)) == 3 and lines.line(("t", "m", 1, 1)) == 4
    assert lines.line(("t", "i", "d", 1)) == 6
    assert lines.line(("t", "quoted.key")) == 7
    assert lines.line(("t", "m", 9)) == 3            # not there: the nearest prefix
    assert lines.line(("nothing",)) == 1


def test_expressions_evaluate_as_python_writes_them():
    assert evaluate(parse("0.1 + 0.2", ()), {}) == 0.1 + 0.2
    assert evaluate(parse("a / 3 * b", ("a", "b")), {"a": 1.0, "b": 3.0}) == 1.0 / 3 * 3.0
    assert evaluate(parse("max(a, 2) ** 2 - pi", ("a",)), {"a": 1.0}) == 4 - math.pi
    assert evaluate(parse(2, ()), {}) == 2.0
    for text, reason in (("__import__('os')", "unknown function"), ("a.b", "Attribute"),
                         ("[1]", "List"), ("lambda: 1", "Lambda"), ("x if y else z", "IfExp"),
                         ("1 +", "not an expression"), ("'s'", "is not a number")):
        with pytest.raises(ExpressionError, match=reason):
            parse(text, ("a", "x", "y", "z"))
