"""The chain family: the shipped examples are its members, and each member is the chain
of masses and springs it says (hand-worked F of two masses, stable, coupled)."""
import numpy as np
import pytest

from spikekal.models.chain import SIZES, chain_model, chain_text
from spikekal.models.config import config_for
from spikekal.models.scenarios.simulation import simulate
from tests.support.paths import EXAMPLES


@pytest.mark.parametrize("n", [8, 16])
def test_the_examples_are_members_of_the_family(n):
    assert (EXAMPLES / f"chain{n}.toml").read_text() == chain_text(n)


def test_two_masses_by_hand():
    model = chain_model(4)
    values = model.values()
    dt, k, c = values["dt"], values["k"], values["c"]
    # p' = p + dt v; v' = v + dt (K p' - c v), K = k [[-2, 1], [1, -2]]
    K = k * np.array([[-2.0, 1.0], [1.0, -2.0]])
    F = np.block([[np.eye(2), dt * np.eye(2)],
                  [dt * K, np.eye(2) + dt ** 2 * K - dt * c * np.eye(2)]])
    np.testing.assert_allclose(model.matrix("F", values), F, rtol=1e-15)
    np.testing.assert_array_equal(model.matrix("H", values), [[1, 0, 0, 0], [0, 1, 0, 0]])


@pytest.mark.parametrize("n", SIZES)
def test_every_member_is_stable_coupled_and_fits_the_network(n):
    model = chain_model(n)
    F = model.matrix("F", model.values())
    assert np.abs(np.linalg.eigvals(F)).max() < 1
    scenario = simulate(model, 0, steps=20)
    cfg = config_for(scenario)
    # the chain couples every state: no gain element is structurally zero
    assert len(cfg.gain_elements) == n * scenario.m == cfg.n_outputs
    assert scenario.m == (1 if n == 2 else 2)
    # the innovation sees an observed mass and its velocity within one step
    assert len(cfg.adapted_elements) == 2 * scenario.m * scenario.m
