"""Adaptive KF: it recovers the observation noise and moves the Q scale towards the truth."""
import math

import numpy as np
import pytest

from spikekal.models.filters.adaptive import AdaptiveKalmanFilter, make_adaptive
from spikekal.models.filters.base import run_filter
from spikekal.models.filters.kalman import make_kf
from spikekal.models.scenarios import make
from spikekal.models.scenarios.models import LinearModel


def scalar(**options):
    """F = H = 1, Q = 1, R = 2, x0 = 0, P0 = 4, forgetting weight 1/10."""
    return AdaptiveKalmanFilter(LinearModel([[1.0]], [[1.0]]), [[1.0]], [[2.0]], [0.0],
                                [[4.0]], window=10.0, **options)


def test_two_steps_by_hand():
    f = scalar(q_rate=0.5)
    assert f.c0[0] == 6.0                     # E[e^2] starts at P0 + R
    f.predict()                               # P = 5
    f.update([3.0])                           # e = 3: c0 = 0.9 * 6 + 0.1 * 9 = 6.3
    assert f.c0[0] == pytest.approx(6.3) and f.q_scale == 1.0    # no lag-1 pair yet
    assert f.R[0, 0] == pytest.approx(1.3)    # c0 - H P H^T = 6.3 - 5
    x1, p1 = 15 / 6.3, 5 * 1.3 / 6.3          # the KF update with that R
    assert f.x[0] == pytest.approx(x1) and f.P[0, 0] == pytest.approx(p1)
    f.predict()                               # Q = 1 * Q_shape: P = p1 + 1
    f.update([x1 + 2.0])                      # e = 2: c0 = 0.9 * 6.3 + 0.1 * 4 = 6.07
    assert f.c0[0] == pytest.approx(6.07)
    assert f.c1[0] == pytest.approx(0.6)      # 0.9 * 0 + 0.1 * 2 * 3
    assert f.q_scale == pytest.approx(math.exp(0.5 * 0.6 / 6.07))
    assert f.R[0, 0] == pytest.approx(6.07 - (p1 + 1.0))
    f.predict()
    assert f.Q[0, 0] == pytest.approx(f.q_scale)   # Q keeps its shape, times the scale


def test_r_has_a_floor_and_the_q_scale_its_limits():
    f = scalar(r_floor=0.5)                   # R never below 0.5 * 2
    f.predict()
    f.update([0.0])                           # c0 - H P H^T = 5.4 - 5 = 0.4: the floor
    assert f.R[0, 0] == 1.0
    for second, limit in ((2.0, 1.5), (-2.0, 0.5)):   # lag-1 correlation of either sign
        f = scalar(q_rate=100.0, q_limits=(0.5, 1.5))
        f.predict()
        f.update([3.0])
        f.predict()
        f.update([f.x[0] + second])
        assert f.q_scale == limit


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("r_mismatch", [10.0, 0.1])
def test_recovers_the_observation_noise(seed, r_mismatch):
    s = make("linear", seed, q_mismatch=1.0, r_mismatch=r_mismatch)
    f = make_adaptive(s)
    run_filter(f, s)
    ratio = np.diag(f.R) / np.diag(s.R_true[-1])
    assert np.all(np.abs(ratio - 1) < 0.2), f"seed {seed}: R / true R = {ratio}"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_q_scale_moves_towards_the_truth(seed):
    # Starting with Q ten times too small, the effective Q ends within 4x of the truth.
    s = make("linear", seed, q_mismatch=0.1, r_mismatch=1.0)
    f = make_adaptive(s)
    run_filter(f, s)
    assert 0.25 < 0.1 * f.q_scale < 4, f"seed {seed}: Q scale {0.1 * f.q_scale}"


@pytest.mark.parametrize("name", ["linear", "lorenz"])
def test_beats_the_mismatched_filter_in_the_papers_setting(name):
    s = make(name, 4)
    err = {}
    for label, factory in (("kf", make_kf), ("adaptive", make_adaptive)):
        est, _ = run_filter(factory(s), s)
        err[label] = np.mean((est - s.truth) ** 2, axis=0)
    assert np.all(err["adaptive"] < err["kf"]), err


def test_runs_through_missed_frames_within_its_limits():
    s = make("uav", 0, steps=200, miss_prob=0.3)
    f = make_adaptive(s)
    est, _ = run_filter(f, s)
    assert np.isfinite(est).all() and f.q_limits[0] <= f.q_scale <= f.q_limits[1]


def test_with_r_held_only_the_q_scale_moves():
    """The two steps by hand with ``adapt_r`` false: R stays 2, the KF update uses it, and
    the Q scale follows the same lag-1 correlation."""
    f = scalar(q_rate=0.5, adapt_r=False)
    f.predict()                               # P = 5
    f.update([3.0])                           # c0 = 6.3 as before
    assert f.R[0, 0] == 2.0
    assert f.x[0] == pytest.approx(15 / 7) and f.P[0, 0] == pytest.approx(10 / 7)
    f.predict()
    f.update([f.x[0] + 2.0])                  # c1 = 0.6, c0 = 6.07
    assert f.R[0, 0] == 2.0 and f.q_scale == pytest.approx(math.exp(0.5 * 0.6 / 6.07))


def test_a_track_holds_the_r_its_likelihood_fitted(tmp_path):
    """On a track with the noise from the data, make_adaptive holds R (a manoeuvre's
    innovations are process noise); with r given by the user, R adapts as elsewhere."""
    from spikekal.models.observations import read_track

    rng = np.random.default_rng(22)
    t = np.arange(200.0)
    east, north = 2000 * np.sin(t / 30), 2000 * np.cos(t / 30)
    rows = ["t,E,N"] + [f"{a},{b + rng.normal(0, 20)},{c + rng.normal(0, 20)}"
                        for a, b, c in zip(t, east, north, strict=True)]
    path = tmp_path / "turn.csv"
    path.write_text("\n".join(rows) + "\n")
    fitted = read_track(path).scenario
    f = make_adaptive(fitted)
    start = f.R.copy()
    run_filter(f, fitted)
    assert fitted.r_fitted and np.array_equal(f.R, start)
    given = read_track(path, r=20.0).scenario
    f = make_adaptive(given)
    run_filter(f, given)
    assert not given.r_fitted and not np.array_equal(f.R, given.R)
