"""The fixed point on model files against the float filters: the pendulum's Spike-Kal
(sin and cos lowered), a chain's (blocks of four solved by LDL^T) and the teacher of
four observations (S by LDL^T), each MSE close to the float model's."""
import numpy as np
import pytest

from spikekal.models.chain import chain_text
from spikekal.models.filters.base import run_filter
from spikekal.models.filters.kalman import make_kf
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.fixedpoint.golden import build_program, run_golden
from spikekal.models.modelfile.reader import parse_model, read_model
from spikekal.models.scenarios.simulation import simulate
from tests.support.paths import EXAMPLES


def mse(x, scenario):
    return np.mean((x - scenario.truth) ** 2, axis=0)


def four_observations():
    """chain8 observed at every one of its four masses."""
    text = chain_text(8).replace(
        "H = [[1, 0, 0, 0, 0, 0, 0, 0],\n     [0, 0, 0, 1, 0, 0, 0, 0]]",
        "H = [[1, 0, 0, 0, 0, 0, 0, 0],\n     [0, 1, 0, 0, 0, 0, 0, 0],\n"
        "     [0, 0, 1, 0, 0, 0, 0, 0],\n     [0, 0, 0, 1, 0, 0, 0, 0]]").replace(
        'observations = ["y1", "y4"]', 'observations = ["y1", "y2", "y3", "y4"]').replace(
        'R = { diagonal = ["r ** 2", "r ** 2"] }',
        'R = { diagonal = ["r ** 2", "r ** 2", "r ** 2", "r ** 2"] }')
    return parse_model(text, "chain8-4.toml")


def test_the_teacher_of_four_observations():
    scenario = simulate(four_observations(), 0, steps=600)
    fixed = run_golden(build_program(scenario, variant="kf")).x
    float_kf = run_filter(make_kf(scenario), scenario)[0]
    np.testing.assert_allclose(mse(fixed, scenario), mse(float_kf, scenario), rtol=0.01)


@pytest.mark.parametrize("seeds", [pytest.param(1, id="1 seed"),
                                   pytest.param(10, id="10 seeds", marks=pytest.mark.slow)])
def test_the_pendulum_fixed_point_is_the_float_spikekal(seeds):
    model = read_model(EXAMPLES / "pendulum.toml")
    fixed, floats = [], []
    for seed in range(seeds):
        scenario = simulate(model, seed, steps=1000 if seeds == 1 else 3000)
        fixed.append(mse(run_golden(build_program(scenario)).x, scenario))
        floats.append(mse(run_filter(make_spikekal(scenario), scenario)[0], scenario))
    ratio = np.mean(fixed, axis=0) / np.mean(floats, axis=0)
    # one seed's ratio moves by a few %: rounding moves the network's spike times
    np.testing.assert_allclose(ratio, 1.0, atol=0.06 if seeds == 1 else 0.03,
                               err_msg=f"{seeds} seeds")


@pytest.mark.slow
def test_a_chain_fixed_point_is_the_float_spikekal():
    model = parse_model(chain_text(6), "chain6.toml")
    fixed, floats = [], []
    for seed in range(3):
        scenario = simulate(model, seed)
        fixed.append(mse(run_golden(build_program(scenario)).x, scenario))
        floats.append(mse(run_filter(make_spikekal(scenario), scenario)[0], scenario))
    ratio = np.mean(fixed, axis=0) / np.mean(floats, axis=0)
    np.testing.assert_allclose(ratio, 1.0, atol=0.03)
