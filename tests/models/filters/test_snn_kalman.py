"""SNN-Kalman re-implementation: neuron counts, the error features, the push-pull
encoder and integrating decoder, constant-reward R-STDP bounds, convergence of the
gain toward the KF's and finite, in-track runs on the default scenarios."""
import numpy as np
import pytest

from spikekal.models.filters.base import run_filter
from spikekal.models.filters.snn_kalman import W_MAX, W_MIN, SNNKalman, make_snn_kalman
from spikekal.models.structure import steady_gain
from spikekal.models.scenarios import make
from spikekal.models.scenarios.models import LinearModel, constant_velocity


def _filter(seed=0):
    model = LinearModel(constant_velocity(0.01), np.hstack([np.eye(2), np.zeros((2, 2))]))
    return SNNKalman(model, np.zeros(4), 0.01, seed, gain_scale=np.ones((4, 2)))


@pytest.mark.parametrize("name, neurons", [("linear", 28), ("uav", 28), ("lorenz", 14)])
def test_neuron_counts_match_the_papers_tables(name, neurons):
    assert make_snn_kalman(make(name, 0)).neurons == neurons


def test_features_are_positive_when_successive_innovations_agree():
    f = _filter()
    f.F = constant_velocity(0.01)
    f.dy_prev = np.array([2.0, -1.0])
    agree = f._features(np.array([1.0, -3.0]))
    assert (agree > 0).all()                 # gain too small on both axes: push
    f.dy_prev = np.array([2.0, -1.0])
    alternate = f._features(np.array([-1.0, 3.0]))
    assert (alternate < 0).all()             # overshoot on both axes: pull


def test_zero_features_hold_both_networks_at_rheobase():
    f = _filter()
    for _ in range(50):
        f._run(np.zeros(6))
    assert not f.k.any()            # no input spike in either network: the gain stays 0


def test_positive_error_drives_the_gain_up_and_negative_down():
    f = _filter()
    for _ in range(300):            # R-STDP must first grow the weights
        f._run(np.full(6, 3.0))     # SNN+ driven, SNN- silent
    up = f.k.copy()
    assert (up > 0).all()
    assert not f.sig_out[1].any()
    for _ in range(300):
        f._run(np.full(6, -3.0))    # SNN- driven: the gain comes back down
    assert (f.k < up).all()
    assert f.sig_out[0].max() < 1e-6          # SNN+ silent since the switch


def test_constant_reward_moves_weights_within_the_published_bounds():
    f = _filter(seed=5)
    w0 = f.w.copy()
    for _ in range(200):
        f._run(np.full(6, 3.0))
    assert not np.array_equal(f.w, w0)
    assert f.w.min() >= W_MIN and f.w.max() <= W_MAX


def test_gain_moves_toward_the_kalman_steady_gain_on_a_short_linear_run():
    scenario = make("linear", 0, steps=1500)
    K_kf, _ = steady_gain(scenario)
    _, gains = run_filter(make_snn_kalman(scenario), scenario)
    assert np.all(np.isfinite(gains))
    used = K_kf != 0
    start = np.abs(K_kf[used]).sum()                       # the SNN starts from K = 0
    end = np.abs(gains[-1][used] - K_kf[used]).sum()
    assert end < 0.5 * start, (gains[-1], K_kf)


def _worst_innovation_sigmas(name, seed, **options):
    """Largest |innovation| over the run in the KF's predicted innovation sigmas."""
    scenario = make(name, seed, **options)
    _, S = steady_gain(scenario)
    est, _ = run_filter(make_snn_kalman(scenario), scenario)
    assert np.all(np.isfinite(est))
    prior = np.array([scenario.model.f(x) for x in est[:-1]]) @ scenario.H.T
    dy = scenario.obs[1:] - prior
    return np.nanmax(np.abs(dy) / np.sqrt(np.diag(S)))


@pytest.mark.parametrize("name, steps", [("linear", 1000), ("lorenz", 1000), ("uav", 600)])
def test_stays_on_track_without_a_guard(name, steps):
    # B's removed guard restarted the estimate beyond 20 predicted sigmas
    assert _worst_innovation_sigmas(name, 0, steps=steps) < 20


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "lorenz", "uav"])
@pytest.mark.parametrize("seed", [1, 2])
def test_stays_on_track_over_default_runs(name, seed):
    assert _worst_innovation_sigmas(name, seed) < 20, f"seed {seed}"
