"""Scenarios: reproducible by seed, noise drawn with the stated covariances, bad options refused."""
import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.models.filters.base import run_filter
from spikekal.models.filters.kalman import make_kf
from spikekal.api.tables import PAPER
from spikekal.models.scenarios import NAMES, make
from spikekal.models.scenarios.models import white_noise_acceleration

SHORT = {"steps": 300}


@pytest.mark.parametrize("name", ["linear", "lorenz", "uav"])
def test_same_seed_same_data_other_seed_other_data(name):
    a, b, c = make(name, 7, **SHORT), make(name, 7, **SHORT), make(name, 8, **SHORT)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.truth, b.truth)
    assert not np.allclose(np.nan_to_num(a.obs), np.nan_to_num(c.obs))


@pytest.mark.parametrize("name,n,m,names", [
    ("linear", 4, 2, ("X", "Y", "Vx", "Vy")),
    ("lorenz", 3, 1, ("X1", "X2", "X3")),
    ("uav", 4, 2, ("Horizontal", "Vertical")),
])
def test_shapes_and_reported_columns(name, n, m, names):
    s = make(name, 0, **SHORT)
    assert (s.n, s.m, s.T) == (n, m, 300)
    assert s.truth.shape == (300, n) and s.obs.shape == (300, m)
    assert s.Q_true.shape == (300, n, n) and s.R_true.shape == (300, m, m)
    assert s.reported_names == names
    assert s.nonlinear == (name == "lorenz")


def test_paper_time_steps_and_lengths():
    assert (make("linear", 0).dt, make("linear", 0).T) == (0.01, 3000)
    assert (make("lorenz", 0).dt, make("lorenz", 0).T) == (0.01, 3000)
    uav = make("uav", 0)
    assert uav.dt == 0.033 and abs(uav.T * uav.dt - 100) < 0.1


def test_linear_noise_has_the_true_covariances():
    s = make("linear", 3, steps=20000)
    w = s.truth[1:] - s.truth[:-1] @ s.model.F.T
    v = s.obs - s.truth @ s.H.T
    Q = white_noise_acceleration(0.01, s.params["q"])
    R = np.diag(np.square(s.params["r"]))
    # Whitened by the stated covariance, the draws must have unit covariance
    # (20000 samples: each entry's sampling std is about 0.007).
    for draws, cov in ((w, Q), (v, R)):
        white = np.linalg.solve(np.linalg.cholesky(cov), draws.T)
        np.testing.assert_allclose(np.cov(white), np.eye(len(cov)), atol=0.04)


def test_mismatch_factors_apply_to_the_filters_noise_only():
    s = make("linear", 0, steps=10, q_mismatch=0.5, r_mismatch=4.0)
    np.testing.assert_allclose(s.Q, 0.5 * s.Q_true[0])
    np.testing.assert_allclose(s.R, 4.0 * s.R_true[0])


@pytest.mark.parametrize("base", ["linear", "lorenz", "uav"])
def test_step_variant_changes_the_noise_mid_run(base):
    s = make(base + "-step", 0, **SHORT)
    same = make(base, 0, noise_step=True, **SHORT)
    np.testing.assert_array_equal(s.obs, same.obs)
    assert s.name == base + "-step"
    p, half = s.params, 150                      # step_at 0.5 of 300 steps
    np.testing.assert_array_equal(s.Q_true[half - 1], s.Q_true[0])
    np.testing.assert_array_equal(s.R_true[half - 1], s.R_true[0])
    np.testing.assert_allclose(s.Q_true[half], p["step_q"] * s.Q_true[0])
    if base == "uav":   # inlier variance x step_r, outlier part unchanged
        pout, r2 = p["outlier_prob"], np.square(p["r"])
        np.testing.assert_allclose(np.diag(s.R_true[half]) - np.diag(s.R_true[0]),
                                   (1 - pout) * (p["step_r"] - 1) * r2)
    else:
        np.testing.assert_allclose(s.R_true[half], p["step_r"] * s.R_true[0])


def test_uav_has_missed_frames_and_outliers():
    s = make("uav", 1)
    missed = np.isnan(s.obs[:, 0])
    assert abs(missed.mean() - s.params["miss_prob"]) < 0.015
    err = np.abs(s.obs[~missed] - s.truth[~missed, :2])
    assert (err > 6 * np.array(s.params["r"])).any(axis=1).mean() > 0.005
    est, _ = run_filter(make_kf(s), s)          # missed frames are predict-only, no NaN leaks
    assert np.isfinite(est).all()


@pytest.mark.parametrize("name,options,words", [
    ("circle", {}, "unknown scenario"),
    ("linear", {"gravity": 1.0}, "no option 'gravity'"),
    ("linear", {"r": -1.0}, "r must be >= 0"),
    ("lorenz", {"q": -0.1}, "q must be >= 0"),
    ("uav", {"q_mismatch": 0.0}, "q_mismatch must be > 0"),
    ("linear", {"steps": 1}, "steps"),
    ("uav", {"miss_prob": 2.0}, "miss_prob must be in [0, 1]"),
    ("uav", {"step_q": 2.0}, "step_q must be 1"),
    ("linear", {"noise_step": "yes"}, "true or false"),
])
def test_bad_options_are_user_errors(name, options, words):
    with pytest.raises(UserError) as info:
        make(name, 0, **options)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_names_list_the_step_variants():
    assert set(NAMES) == {"linear", "lorenz", "uav", "linear-step", "lorenz-step", "uav-step"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "lorenz", "uav"])
def test_mismatched_kf_sits_in_the_papers_range(name):
    # The documented tuning (docs/reproduction.md): within 15 % of the paper's KF row.
    paper_kf = PAPER[name]["EKF" if name == "lorenz" else "KF"][1]
    mse = []
    for seed in range(10):
        s = make(name, seed)
        est, _ = run_filter(make_kf(s), s)
        mse.append(np.mean((est - s.truth)[:, list(s.reported)] ** 2, axis=0))
    np.testing.assert_allclose(np.mean(mse, axis=0), paper_kf, rtol=0.15)
