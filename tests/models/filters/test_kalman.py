"""KF/EKF against hand-worked steps, the closed-form steady-state gain, finite differences
and a fine reference integration of the Lorenz system."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from spikekal.models.filters.base import missing, run_filter
from spikekal.models.filters.kalman import KalmanFilter, OracleKalmanFilter, make_oracle
from spikekal.models.scenarios import make
from spikekal.models.scenarios.models import LinearModel
from spikekal.models.scenarios.simulation import rk4


def lorenz_model():
    """The filters' Lorenz model (the built-in model file's, dt = 0.01)."""
    return make("lorenz", 0, steps=2).model


def lorenz_field(a, b, c):
    """The paper's vector field (eq. 13), written out."""
    return 10.0 * (b - a), a * (28.0 - c) - b, a * b - 8.0 / 3.0 * c


def scalar_filter(a=1.0, q=1.0, r=1.0, x0=0.0, p0=1.0):
    return KalmanFilter(LinearModel([[a]], [[1.0]]), [[q]], [[r]], [x0], [[p0]])


def test_two_steps_scalar_by_hand():
    # F = H = Q = R = 1, x0 = 0, P0 = 1.
    kf = scalar_filter()
    kf.predict()                      # x = 0, P = 2
    kf.update([2.0])                  # S = 3, K = 2/3, x = 4/3, P = 2/3
    assert kf.K[0, 0] == pytest.approx(2 / 3)
    assert kf.x[0] == pytest.approx(4 / 3)
    assert kf.P[0, 0] == pytest.approx(2 / 3)
    kf.predict()                      # x = 4/3, P = 5/3
    kf.update([1.0])                  # S = 8/3, K = 5/8, x = 4/3 - 5/24 = 9/8, P = 5/8
    assert kf.K[0, 0] == pytest.approx(5 / 8)
    assert kf.x[0] == pytest.approx(9 / 8)
    assert kf.P[0, 0] == pytest.approx(5 / 8)


def test_one_step_constant_velocity_by_hand():
    # F = [[1, 1], [0, 1]], H = [1, 0], Q = 0, R = 1, P0 = I, x0 = 0, z = 1:
    # prior P = [[2, 1], [1, 1]], S = 3, K = [2/3, 1/3], x = [2/3, 1/3],
    # posterior P = [[2/3, 1/3], [1/3, 2/3]].
    model = LinearModel([[1.0, 1.0], [0.0, 1.0]], [[1.0, 0.0]])
    kf = KalmanFilter(model, np.zeros((2, 2)), [[1.0]], [0.0, 0.0], np.eye(2))
    kf.predict()
    np.testing.assert_allclose(kf.P, [[2, 1], [1, 1]])
    kf.update([1.0])
    np.testing.assert_allclose(kf.K, [[2 / 3], [1 / 3]])
    np.testing.assert_allclose(kf.x, [2 / 3, 1 / 3])
    np.testing.assert_allclose(kf.P, [[2 / 3, 1 / 3], [1 / 3, 2 / 3]])


@pytest.mark.parametrize("a,q,r", [(0.9, 0.5, 2.0), (1.0, 0.01, 1.0), (1.2, 1.0, 0.3)])
def test_gain_converges_to_the_riccati_closed_form(a, q, r):
    # Prior variance P solves P = a^2 P r / (P + r) + q, i.e.
    # P^2 + (r - a^2 r - q) P - q r = 0; the steady gain is P / (P + r).
    b = r - a * a * r - q
    P = (-b + math.sqrt(b * b + 4 * q * r)) / 2
    kf = scalar_filter(a, q, r, p0=10.0)
    for z in np.random.default_rng(1).standard_normal(500):
        kf.predict()
        kf.update([z])
    assert kf.K[0, 0] == pytest.approx(P / (P + r), rel=1e-9)


def test_joseph_form_keeps_an_ill_conditioned_covariance_symmetric():
    # A vague prior (P0 = 1e8 I) and a precise sensor (R = 1e-6): K H is within 1e-14 of
    # the identity on position. A covariance is symmetric; the Joseph form
    # (I - KH) P (I - KH)^T + K R K^T keeps it so to rounding (here below 1e-18 of its
    # size), while the short form (I - KH) P, equal in exact arithmetic, loses about
    # 4e-6 of it in the second update.
    model = LinearModel([[1.0, 1.0], [0.0, 1.0]], [[1.0, 0.0]])
    kf = KalmanFilter(model, 1e-4 * np.eye(2), [[1e-6]], [0.0, 0.0], 1e8 * np.eye(2))
    rng = np.random.default_rng(0)
    for k in range(5):
        kf.predict()
        kf.update([k + 1e-3 * rng.standard_normal()])
        assert np.abs(kf.P - kf.P.T).max() <= 1e-12 * np.abs(kf.P).max(), f"step {k}"
        assert np.linalg.eigvalsh(kf.P).min() > 0


def test_two_observations_with_different_noise_by_hand():
    # F = H = I, Q = 0, P0 = I, R = diag(1, 3): prior P = I, S = diag(2, 4), so
    # K = P S^-1 = diag(1/2, 1/4), x = K z, posterior P = diag(1/2, 3/4)
    model = LinearModel(np.eye(2), np.eye(2))
    kf = KalmanFilter(model, np.zeros((2, 2)), np.diag([1.0, 3.0]), [0.0, 0.0], np.eye(2))
    kf.predict()
    kf.update([2.0, 4.0])
    np.testing.assert_allclose(kf.K, np.diag([0.5, 0.25]))
    np.testing.assert_allclose(kf.x, [1.0, 1.0])
    np.testing.assert_allclose(kf.P, np.diag([0.5, 0.75]))


def test_oracle_uses_the_true_noise_of_each_step_in_turn():
    model = LinearModel([[1.0]], [[1.0]])
    Q_true = [np.array([[q]]) for q in (1.0, 2.0, 3.0)]
    R_true = [np.array([[r]]) for r in (10.0, 20.0, 30.0)]
    oracle = OracleKalmanFilter(model, Q_true, R_true, [0.0], [[1.0]])
    seen = []
    for _ in range(4):                        # past the schedule the last step's noise stays
        oracle.predict()
        seen.append((oracle.Q[0, 0], oracle.R[0, 0]))
        oracle.update([0.0])
    assert seen == [(1.0, 10.0), (2.0, 20.0), (3.0, 30.0), (3.0, 30.0)]
    # the first step's prior variance is P0 + Q_true[0]
    first = OracleKalmanFilter(model, Q_true, R_true, [0.0], [[1.0]])
    first.predict()
    assert first.P[0, 0] == 2.0


def test_missing_frames_are_none_or_any_nan():
    assert missing(None) and missing([1.0, math.nan]) and missing(np.array([math.nan]))
    assert not missing([1.0, 2.0]) and not missing(np.zeros(1))


def test_run_records_each_steps_estimate_and_gain():
    class Counting:
        """A stand-in filter whose state and gain are the number of steps so far."""

        def __init__(self):
            self.x, self.K = np.zeros(1), np.zeros((1, 1))

        def predict(self):
            self.x = self.x + 1

        def update(self, z):
            self.K = self.x.reshape(1, 1) * 10

    scenario = SimpleNamespace(T=3, n=1, m=1, obs=np.zeros((3, 1)))
    est, gains = run_filter(Counting(), scenario)
    assert est[:, 0].tolist() == [1.0, 2.0, 3.0] and gains[:, 0, 0].tolist() == [10.0, 20.0, 30.0]


def test_missed_frame_is_predict_only():
    kf = scalar_filter()
    kf.predict()
    x, P = kf.x.copy(), kf.P.copy()
    kf.update(None)
    kf.update([math.nan])
    assert kf.x == x and kf.P == P


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lorenz_jacobian_matches_finite_differences(seed):
    model = lorenz_model()
    x = np.random.default_rng(seed).uniform([-20, -25, 5], [20, 25, 45])
    h = 1e-6
    numeric = np.column_stack([(model.f(x + h * e) - model.f(x - h * e)) / (2 * h)
                               for e in np.eye(3)])
    np.testing.assert_allclose(model.jacobian(x), numeric, rtol=1e-7, atol=1e-8,
                               err_msg=f"seed {seed}")


def test_lorenz_transition_is_close_to_the_matrix_exponential():
    # F(x) is the 5-term Taylor series of exp(A(x) dt); compare with eigendecomposition.
    model = lorenz_model()
    x = np.array([5.0, -3.0, 20.0])
    M = (np.array([[-10, 10, 0], [28, -1, -x[0]], [0, x[0], -8 / 3]])) * 0.01
    vals, vecs = np.linalg.eig(M)
    expm = (vecs @ np.diag(np.exp(vals)) @ np.linalg.inv(vecs)).real
    np.testing.assert_allclose(model.transition(x), expm, atol=1e-6)
    np.testing.assert_allclose(model.f(x), model.transition(x) @ x)


def paper_rk4_step(x, h):
    """Reference: RK4 on the paper's matrix form dx/dt = A(x) x (eq. 13)."""
    def field(x):
        A = np.array([[-10.0, 10.0, 0.0], [28.0, -1.0, -x[0]], [0.0, x[0], -8.0 / 3.0]])
        return A @ x
    k1 = field(x)
    k2 = field(x + 0.5 * h * k1)
    k3 = field(x + 0.5 * h * k2)
    k4 = field(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_lorenz_truth_integrator_matches_a_fine_reference():
    x = np.array([1.0, 1.0, 1.0])
    coarse, fine = x.copy(), x.copy()
    for _ in range(50):                       # 0.5 s
        coarse = rk4(lorenz_field, coarse, 0.01, 10)
        for _ in range(200):
            fine = paper_rk4_step(fine, 0.01 / 200)
    np.testing.assert_allclose(coarse, fine, rtol=1e-6, atol=1e-6)


def test_oracle_follows_the_true_noise_schedule():
    scenario = make("linear-step", 0, steps=40)
    oracle = make_oracle(scenario)
    assert isinstance(oracle, OracleKalmanFilter)
    run_filter(oracle, scenario)
    np.testing.assert_array_equal(oracle.Q, scenario.Q_true[-1])
    assert not np.array_equal(scenario.Q_true[0], scenario.Q_true[-1])


def test_run_returns_estimates_and_gains():
    scenario = make("uav", 0, steps=60)
    kf = KalmanFilter(scenario.model, scenario.Q, scenario.R, scenario.x0, scenario.P0)
    est, gains = run_filter(kf, scenario)
    assert est.shape == (60, 4) and gains.shape == (60, 4, 2)
    assert np.isfinite(est).all()
