"""The IMM against filterpy's IMMEstimator on the same models, step by step, and its
missed-frame and identical-modes limits by hand."""
import filterpy.kalman as filterpy_kalman
import numpy as np
import pytest

from spikekal.models.filters.base import run_filter
from spikekal.models.filters.imm import IMM, make_imm, switching_matrix
from spikekal.models.filters.kalman import make_kf
from spikekal.models.scenarios import make


def _filterpy_bank(scenario, factors):
    """filterpy's KalmanFilter per mode: the scenario's model, Q x factor, the filters' R."""
    bank = []
    for factor in factors:
        kf = filterpy_kalman.KalmanFilter(dim_x=scenario.n, dim_z=scenario.m)
        kf.F = np.array(scenario.model.F)
        kf.H = np.array(scenario.H)
        kf.Q = factor * np.array(scenario.Q)
        kf.R = np.array(scenario.R)
        kf.x = np.array(scenario.x0, dtype=float)
        kf.P = np.array(scenario.P0, dtype=float)
        bank.append(kf)
    return bank


@pytest.mark.parametrize(("name", "factors", "M"), [
    ("uav", (1.0, 10.0, 100.0), switching_matrix(3, 0.95)),       # the tables' IMM
    ("linear", (0.5, 20.0), np.array([[0.9, 0.1], [0.3, 0.7]])),  # M not symmetric: i -> j
])
def test_imm_equals_filterpy_step_by_step(name, factors, M):
    seed = 3
    # no missed frames: filterpy keeps a stale likelihood there, ours none (mu = cbar)
    scenario = make(name, seed, steps=200, **({"miss_prob": 0.0} if name == "uav" else {}))
    k = len(factors)
    ours = IMM([scenario.model] * k, [f * scenario.Q for f in factors], scenario.R,
               scenario.x0, scenario.P0, np.full(k, 1 / k), M)
    bank = _filterpy_bank(scenario, factors)
    theirs = filterpy_kalman.IMMEstimator(bank, np.full(k, 1 / k), M)
    for t, z in enumerate(scenario.obs):
        ours.predict()
        theirs.predict()
        checks = [("each mode's prior x", ours.xs, [f.x for f in bank]),
                  ("each mode's prior P", ours.Ps, [f.P for f in bank])]
        ours.update(z)
        theirs.update(z)
        checks += [("posterior x", ours.x, theirs.x), ("posterior P", ours.P, theirs.P),
                   ("mode probabilities", ours.mu, theirs.mu),
                   ("log-likelihoods", ours.log_likelihood, [f.log_likelihood for f in bank])]
        for what, got, want in checks:
            np.testing.assert_allclose(got, np.array(want), rtol=1e-9, atol=1e-9,
                                       err_msg=f"{name} seed {seed}, step {t}: {what}")


def test_missed_frame_keeps_the_predicted_mode_probabilities():
    scenario = make("uav", 1, steps=50)
    imm = make_imm(scenario)
    for z in scenario.obs[:20]:
        imm.predict()
        imm.update(z)
    mu = imm.mu.copy()
    imm.predict()
    imm.update(None)
    np.testing.assert_allclose(imm.mu, mu @ imm.M)
    np.testing.assert_allclose(imm.x, imm.mu @ imm.xs)


def test_identical_modes_are_the_kalman_filter():
    scenario = make("linear", 2, steps=400)
    imm = IMM([scenario.model] * 2, [scenario.Q] * 2, scenario.R, scenario.x0, scenario.P0,
              [0.3, 0.7], switching_matrix(2, 0.8))
    np.testing.assert_allclose(run_filter(imm, scenario)[0], run_filter(make_kf(scenario),
                                                                        scenario)[0],
                               rtol=1e-9, atol=1e-9)


def test_bad_switching_matrix_is_refused():
    scenario = make("linear", 0, steps=5)
    with pytest.raises(ValueError, match="rows"):
        IMM([scenario.model] * 2, [scenario.Q] * 2, scenario.R, scenario.x0, scenario.P0,
            [0.5, 0.5], np.array([[0.9, 0.2], [0.1, 0.9]]))
