"""Spike-Kal: the structure derived from the model (structural zeros, parity, the
adaptation gate), the prediction-error sensitivities and block solve, the teacher
phase, the ablations and configuration validation."""
import numpy as np
import pytest

from spikekal.models.config import NetworkConfig
from spikekal.errors import UserError
from spikekal.models import structure
from spikekal.models.filters.spikekal import ABLATIONS, make_spikekal
from spikekal.models.config import config_for
from spikekal.models.scenarios import make
from spikekal.models.scenarios.models import LinearModel
from spikekal.models.snn.pem import (PredictionErrorAdapter, block_solve, pow2_exponent,
                                     pow2_reciprocal)


def _run(filt, scenario, steps, start=0):
    for z in scenario.obs[start:start + steps]:
        filt.predict()
        filt.update(z)


# ---- structure ---------------------------------------------------------------------------

def test_linear_structure_two_decoupled_axes():
    cfg = config_for(make("linear", 0, steps=20))
    # K is 4 x 2 (X, Y, Vx, Vy from X, Y): the cross-axis elements are structurally zero
    assert cfg.gain_elements == (0, 3, 4, 7)
    assert cfg.odd_elements == () and cfg.parity_state == -1
    assert cfg.adapted_elements == (0, 3, 4, 7)      # positions and velocities seen in one step
    assert cfg.state_inputs == () and cfg.neurons == 5  # the bias neuron and four outputs


def test_lorenz_structure_odd_x3_gain_not_adapted():
    cfg = config_for(make("lorenz", 0, steps=20))
    assert cfg.gain_elements == (0, 1, 2)
    assert cfg.odd_elements == (2,) and cfg.parity_state == 0
    assert cfg.adapted_elements == (0, 1)            # X3 is seen only through X2
    assert cfg.state_inputs == (0,) and cfg.neurons == 5


def test_lorenz_declared_symmetry_and_state_dependence_hold():
    model, rng = make("lorenz", 0, steps=2).model, np.random.default_rng(5)
    S = np.array(model.sign_symmetry)
    for _ in range(5):
        x = rng.normal(0, 10, 3)
        np.testing.assert_allclose(model.f(S * x), S * model.f(x), rtol=1e-12, atol=1e-12)
        y = x.copy()
        y[1:] += rng.normal(0, 5, 2)               # A(x) changes with x1 only
        np.testing.assert_array_equal(model.transition(x), model.transition(np.r_[x[0], y[1:]]))
        assert not np.array_equal(model.transition(x), model.transition(x + [1.0, 0, 0]))


def test_gate_sees_states_within_one_step_hand_worked():
    # a chain x1 <- x2 <- x3 observed through x1: x3 reaches the innovation only in two steps
    F = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    model = LinearModel(F, np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(structure.seen_within_one_step(model, np.zeros(3)),
                                  [True, True, False])
    assert structure.adapted_elements(model, np.zeros(3), (0, 1, 2), 1) == (0, 1)


def test_measured_elements_are_a_unit_rows_own_gains_under_a_diagonal_r():
    """Row j of H the unit vector e_i and R diagonal: K_ij is (H K)_jj = 1 - R_jj S^-1_jj,
    in [0, 1) for every Kalman gain (hand-worked: the constant-velocity pair)."""
    H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    R = np.diag([4.0, 9.0])
    assert structure.measured_elements(H, R, (0, 3, 4, 7)) == (0, 3)
    assert structure.measured_elements(H, R, (3, 4, 7)) == (3,)
    assert structure.measured_elements(H, R + [[0, 1.0], [1.0, 0]], (0, 3, 4, 7)) == ()
    mixed = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 2.0, 0.0, 0.0]])   # a sum, a weight of 2
    assert structure.measured_elements(mixed, R, (0, 3, 4, 7)) == ()
    # the bound itself, on the steady gain of a scenario's KF
    K, _ = structure.steady_gain(make("uav", 0, steps=2))
    assert 0 < K[0, 0] < 1 and 0 < K[1, 1] < 1


def test_a_measured_states_gain_stays_at_most_one(tmp_path):
    """The box's top at a measured element is min(8 K*, 1): on a target seen every 1-8 s
    (seed 1) the adaptation takes the position gain after a long gap to 1.03 without it;
    with it the gain reaches 1 and stops there."""
    scenario = _sparse_track(tmp_path, 1)
    assert config_for(scenario).measured_elements == (0, 3)

    def largest(filt):
        top = 0.0
        for z in scenario.obs:
            filt.predict()
            filt.update(z)
            if not filt.training:
                top = max(top, filt.K[0, 0], filt.K[1, 1])
        return top

    assert largest(make_spikekal(scenario)) == 1.0
    assert largest(make_spikekal(scenario, measured_elements=())) > 1.02


def test_odd_elements_need_a_flip_that_keeps_h_up_to_sign():
    model = make("lorenz", 0, steps=2).model
    assert structure.odd_elements(model, (0, 1, 2)) == ((2,), 0)
    model.H = np.array([[1.0, 0.0, 1.0]])          # the flip now mixes what is observed
    assert structure.odd_elements(model, (0, 1, 2)) == ((), -1)


# ---- prediction-error method ---------------------------------------------------------------

def test_power_of_two_rounding_is_the_leading_one_and_the_bit_after_it():
    assert ([pow2_exponent(x) for x in (1.0, 1.49, 1.5, 3.0, 5.9, 6.0, 0.3)]
            == [0, 0, 1, 2, 2, 3, -2])
    assert pow2_reciprocal(3.0) == 0.25 and pow2_reciprocal(0.0) == 0.0


def test_block_solve_is_the_inverse_up_to_a_power_of_two():
    N = np.array([[4.0, 1.0], [1.0, 2.0]])          # det 7 -> 1/det rounded to 1/8
    g = np.array([1.0, -2.0])
    np.testing.assert_allclose(block_solve(N, g), np.linalg.solve(N, g) * 7 / 8)


@pytest.mark.parametrize("size", [3, 4, 7, 12])
def test_larger_blocks_are_solved_exactly_by_ldl(size):
    rng = np.random.default_rng(size)
    A = rng.normal(size=(size, size))
    N = A @ A.T + 0.1 * np.eye(size)                 # symmetric positive definite
    g = rng.normal(size=size)
    np.testing.assert_allclose(block_solve(N, g, 1e-9), np.linalg.solve(N, g), rtol=1e-9,
                               err_msg=f"seed {size}")
    assert not block_solve(N, g, 0.0).any()          # no ridge: no data, no step


def test_ldl_pivots_are_floored_at_the_ridge():
    # a singular N (rank 1): the second and third pivots would be 0; floored at 0.5
    N = np.outer([1.0, 2.0, 2.0], [1.0, 2.0, 2.0])
    x = block_solve(N, np.array([1.0, 0.0, 0.0]), 0.5)
    assert np.all(np.isfinite(x))
    # by hand: D = (1, 0.5, 0.5), L = [[1, 0, 0], [2, 1, 0], [2, 0, 1]]
    L, D = np.array([[1.0, 0, 0], [2, 1, 0], [2, 0, 1]]), np.array([1.0, 0.5, 0.5])
    np.testing.assert_allclose(x, np.linalg.solve(L @ np.diag(D) @ L.T, [1.0, 0.0, 0.0]))


def _sensitivity(scenario, K, steps, elements):
    cfg = NetworkConfig(n_state=scenario.n, n_obs=scenario.m, gain_elements=elements,
                        adapted_elements=elements, pem_warmup=10 ** 6)
    adapter = PredictionErrorAdapter(cfg, scenario.H)
    model, x = scenario.model, np.array(scenario.x0, dtype=float)
    for z in scenario.obs[:steps]:
        adapter.predict(model.jacobian(x))
        xh = model.f(x)
        e = z - scenario.H @ xh
        d = adapter.step(e, K, np.ones(len(elements)), since_teacher=5)
        assert d is None or not d.any()              # None: no block step due
        x = xh + K @ e
    adapter.predict(model.jacobian(x))
    return adapter.psi


def _prior_after(scenario, K, steps):
    model, x = scenario.model, np.array(scenario.x0, dtype=float)
    for z in scenario.obs[:steps]:
        xh = model.f(x)
        x = xh + K @ (z - scenario.H @ xh)
    return model.f(x)


@pytest.mark.parametrize("name, K", [
    ("linear", np.array([[0.3, 0.01], [0.02, 0.25], [1.5, 0.0], [0.0, 1.2]])),
    ("lorenz", np.array([[0.2], [0.3], [0.05]])),
])
def test_sensitivities_match_finite_differences(name, K):
    # carried with the exact Jacobian, psi is the derivative of the prior
    scenario = make(name, 4, steps=40)
    steps, n, m = 30, K.shape[0], K.shape[1]
    elements = tuple(range(n * m))
    psi = _sensitivity(scenario, K, steps, elements)
    eps = 1e-6
    for el in elements:
        dK = np.zeros(n * m)
        dK[el] = eps
        dK = dK.reshape(n, m)
        fd = ((_prior_after(scenario, K + dK, steps) - _prior_after(scenario, K - dK, steps))
              / (2 * eps))
        np.testing.assert_allclose(psi[el], fd, rtol=1e-4, atol=1e-6,
                                   err_msg=f"{name} element {el}")


@pytest.mark.parametrize("stagger", [False, True])
def test_decimated_step_is_the_block_solve_of_the_summed_gradient(stagger):
    # D = 4: every step returns None but the due ones; a due channel's step is
    # mu N_B^-1 (sum of its g since its last step, after the warm-up), clamped at
    # 4 pem_step_max, N from the due steps' Psi alone with the forgetting 1 - 4 2^-k
    scenario = make("linear", 2, steps=80)
    K = np.array([[0.3, 0.0], [0.0, 0.25], [1.5, 0.0], [0.0, 1.2]])
    elements = (0, 3, 4, 7)
    D, k_lambda, k_mu = 4, 5, 3
    cfg = NetworkConfig(n_state=4, n_obs=2, gain_elements=elements, adapted_elements=elements,
                        pem_warmup=16, pem_outlier=1e3, k_pem_lambda=k_lambda, k_pem_mu=k_mu,
                        k_pem_ridge=15, pem_step_max=0.5, pem_every=D, pem_stagger=stagger)
    adapter = PredictionErrorAdapter(cfg, scenario.H)
    lam = 1 - D * 2.0 ** -k_lambda
    phase = [0, 1] if stagger else [0, 0]
    blocks = [np.array([0, 2]), np.array([1, 3])]          # elements of channel 0, 1
    N = [np.zeros((2, 2)), np.zeros((2, 2))]
    g_sum = np.zeros(4)
    x = np.array(scenario.x0, dtype=float)
    for t, z in enumerate(scenario.obs, start=1):
        adapter.predict(scenario.model.F)
        xh = scenario.model.f(x)
        e = z - scenario.H @ xh
        Psi = adapter.psi @ scenario.H.T
        if t > 16:
            g_sum += Psi @ e
        d = adapter.step(e, K, np.ones(4), since_teacher=5)
        due = [t % D == p for p in phase]
        assert (d is None) == (not any(due)), t
        for j, B in enumerate(blocks):
            if due[j]:
                N[j] = lam * N[j] + (1 - lam) * Psi[B] @ Psi[B].T
                ridged = N[j] + 2.0 ** -15 * np.trace(N[j]) / 2 * np.eye(2)
                want = np.clip(2.0 ** -k_mu * block_solve(ridged, g_sum[B]), -2.0, 2.0)
                np.testing.assert_allclose(d[B], want, rtol=1e-12, err_msg=f"step {t}")
                g_sum[B] = 0.0
            elif d is not None:
                assert not d[B].any()
        x = xh + K @ e


def test_a_step_towards_a_zero_gain_is_scaled_by_the_fall():
    # two adapters on the same innovations, one with k_pem_fall = 2: each of its steps is
    # the other's, three quarters of it where it goes against the element's gain sign
    scenario = make("linear", 3, steps=120)
    K = np.array([[0.3, 0.0], [0.0, 0.25], [1.5, 0.0], [0.0, 1.2]])
    elements, sign = (0, 3, 4, 7), np.array([1.0, -1.0, 1.0, -1.0])
    common = dict(n_state=4, n_obs=2, gain_elements=elements, adapted_elements=elements,
                  pem_warmup=16, pem_outlier=1e3, k_pem_mu=3, pem_step_max=10.0, pem_every=4)
    same = PredictionErrorAdapter(NetworkConfig(**common), scenario.H)
    falls = PredictionErrorAdapter(NetworkConfig(**common, k_pem_fall=2), scenario.H)
    x, scaled, kept = np.array(scenario.x0, dtype=float), 0, 0
    for t, z in enumerate(scenario.obs, start=1):
        for a in (same, falls):
            a.predict(scenario.model.F)
        xh = scenario.model.f(x)
        e = z - scenario.H @ xh
        d = same.step(e, K, np.ones(4), since_teacher=5, sign=sign)
        d_fall = falls.step(e, K, np.ones(4), since_teacher=5, sign=sign)
        if d is not None:
            against = d * sign < 0
            np.testing.assert_allclose(d_fall, np.where(against, 0.75 * d, d), rtol=1e-12,
                                       err_msg=f"step {t}")
            scaled, kept = scaled + (against & (d != 0)).sum(), kept + (~against & (d != 0)).sum()
        x = xh + K @ e
    assert scaled > 0 and kept > 0         # both kinds of step were taken


# ---- the filter ----------------------------------------------------------------------------

def test_state_follows_the_teacher_during_training_and_the_network_after():
    scenario = make("linear", 2)
    filt = make_spikekal(scenario, "teacher-only")
    _run(filt, scenario, filt.cfg.n_train)
    np.testing.assert_array_equal(filt.x, filt.teacher.x)
    teacher_x = filt.teacher.x.copy()
    _run(filt, scenario, 5, start=filt.cfg.n_train)
    assert np.array_equal(filt.teacher.x, teacher_x)      # the teacher has stopped
    net = filt.net
    expected = net.flat(net.decoder.gain(net.pop.dec[net.post], net.parity))
    np.testing.assert_allclose(filt.K.ravel(), expected, atol=1e-15)


@pytest.mark.parametrize("phase, steps", [("steps", 100), ("observations", 119)])
def test_the_teacher_phase_counts_steps_or_observed_steps(phase, steps):
    """n_train = 100 with 19 missed frames among the first 60 steps: counting steps the
    teacher stops after step 99; counting observations (a missed frame gives the network
    no teacher gain to learn) after step 118, the 100th observed one."""
    from dataclasses import replace

    scenario = make("linear", 0, steps=200)
    obs = scenario.obs.copy()
    obs[5:60:3] = np.nan                                  # steps 5, 8, ..., 59
    scenario = replace(scenario, obs=obs)
    filt = make_spikekal(scenario, teacher_phase=phase)
    taught = []
    for z in scenario.obs:
        filt.predict()
        taught.append(filt.training)
        filt.update(z)
    assert taught == [True] * steps + [False] * (200 - steps)


def test_gap_classes_change_nothing_where_no_frame_is_missed():
    """Every step of a fully observed run is of class 0: the filter is the one with a
    single class to the last bit."""
    scenario = make("linear", 0, steps=400)
    assert not np.isnan(scenario.obs).any()
    one = make_spikekal(scenario)
    eight = make_spikekal(scenario, gap_classes=8)
    for z in scenario.obs:
        for filt in (one, eight):
            filt.predict()
            filt.update(z)
        np.testing.assert_array_equal(eight.x, one.x)
        np.testing.assert_array_equal(eight.K, one.K)


def _sparse_track(tmp_path, seed):
    from spikekal.models.observations import read_track
    from tests.models.tracking.simulate import sparse_track_csv

    return read_track(sparse_track_csv(tmp_path / "sparse.csv", seed)).scenario


@pytest.mark.parametrize("seed", [0])
def test_gap_classes_give_a_sparse_track_the_kfs_accuracy(tmp_path, seed):
    """The gain after a gap of g missed frames is its class's (log2 of the interval):
    within 8 % of the KF's MSE on a target seen every 1-8 s, where one constant for
    every gap is 16-48 % above it (seed 0: 295 / 207 against the KF's 200 / 179)."""
    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.kalman import make_kf

    scenario = _sparse_track(tmp_path, seed)

    known = ~np.isnan(scenario.truth[:, 0])             # the grid steps with a fix

    def mse(filt):
        x = run_filter(filt, scenario)[0]
        return np.mean((x[known, :2] - scenario.truth[known, :2]) ** 2, axis=0)

    kf = mse(make_kf(scenario))
    assert np.all(mse(make_spikekal(scenario, gap_classes=8)) <= 1.08 * kf), f"seed {seed}"
    assert np.max(mse(make_spikekal(scenario, gap_classes=1)) / kf) > 1.25, f"seed {seed}"


def test_teacher_phase_brings_the_network_gain_to_the_teachers():
    scenario = make("lorenz", 1)
    filt = make_spikekal(scenario, "teacher-only")
    _run(filt, scenario, filt.cfg.n_train)
    err = np.array(filt.gain_error)
    assert err[-10:].mean() < 0.5 * err[filt.cfg.n_settle:filt.cfg.n_settle + 10].mean()


def test_lorenz_x3_gain_is_carried_by_the_network_alone_and_flips_with_the_lobe():
    scenario = make("lorenz", 0)
    filt = make_spikekal(scenario)
    k3, share, x1 = [], [], []
    for z in scenario.obs:
        filt.predict()
        x1.append(filt.xh[0])
        filt.update(z)
        k3.append(filt.K[2, 0])
        share.append(filt.network_share[2])
    k3, share, x1 = (np.array(v)[filt.cfg.n_train:] for v in (k3, share, x1))
    assert filt.net.decoder.c[2] == 0.0
    np.testing.assert_allclose(k3, share)                  # no constant part
    assert np.all(k3 * np.sign(x1) >= 0)                   # its sign is the lobe's
    assert np.corrcoef(k3, x1)[0, 1] > 0.7                 # and it grows with x1


def test_frozen_teacher_keeps_the_teachers_final_gain():
    scenario = make("linear", 3)
    filt = make_spikekal(scenario, "frozen-teacher")
    _run(filt, scenario, filt.cfg.n_train)
    final = filt.teacher.K.copy()
    _run(filt, scenario, 20, start=filt.cfg.n_train)
    np.testing.assert_array_equal(filt.K, final)


def test_adapted_gain_stays_in_the_box_around_the_teachers():
    scenario = make("linear", 5, q_mismatch=0.01, r_mismatch=30.0)   # far off: the box binds
    filt = make_spikekal(scenario, "decoder-only")
    _run(filt, scenario, scenario.T)
    lo, hi = filt.box
    k = filt.K.ravel()[filt.elements]
    assert np.all(k >= lo - 1e-12) and np.all(k <= hi + 1e-12)
    assert np.all(filt.c >= lo - 1e-12) and np.all(filt.c <= hi + 1e-12)   # no wind-up


def test_decoder_only_has_no_network_and_unknown_ablation_is_refused():
    scenario = make("linear", 0, steps=10)
    filt = make_spikekal(scenario, "decoder-only")
    assert filt.net is None and filt.neurons is None
    assert set(ABLATIONS) == {"full", "teacher-only", "decoder-only", "one-multiply",
                              "frozen-teacher"}
    with pytest.raises(UserError, match="ablation"):
        make_spikekal(scenario, "nonsense")


# ---- configuration ---------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("ticks", 6, "ticks must be a power of two"),
    ("ticks", 512, r"ticks must be an integer in \[1, 256\]"),
    ("k_mem", 16, r"k_mem must be an integer in \[0, 15\]"),
    ("k_lr_w", -1, r"k_lr_w must be an integer in \[0, 15\]"),
    ("w_init", 5.0, "w_init must be a number"),
    ("n_train", 0, r"n_train must be an integer in \[1, 1000000\]"),
    ("teacher_phase", "frames", "teacher_phase must be one of steps, observations"),
    ("gap_classes", 0, r"gap_classes must be an integer in \[1, 16\]"),
    ("k_lr_gap", 16, r"k_lr_gap must be an integer in \[0, 15\]"),
    ("n_settle", 300, r"n_settle must be an integer in \[0, 100\]"),
    ("gain_elements", (0, 9), r"gain_elements must be distinct integers in \[0, 7\]"),
    ("odd_elements", (1,), "odd_elements must be a subset of gain_elements"),
    ("odd_elements", (0,), "parity_state must name a state"),
    ("measured_elements", (1,), "measured_elements must be a subset of gain_elements"),
    ("state_inputs", (4,), r"state_inputs must be distinct integers in \[0, 3\]"),
    ("input_range", (1.0,), "input_range needs one value per state input"),
    ("pem_every", 3, r"pem_every must be a power of two in \[1, 256\]"),
    ("pem_every", 512, r"pem_every must be an integer in \[1, 256\]"),
    ("pem_stagger", 1, "pem_stagger must be true or false"),
])
def test_config_validation_names_the_field_and_range(field, value, message):
    good = dict(n_state=4, n_obs=2, gain_elements=(0, 3))
    good[field] = value
    with pytest.raises(UserError, match=message):
        NetworkConfig(**good)


def test_a_measured_element_cannot_be_odd():
    with pytest.raises(UserError, match="measured_elements must not hold an odd element"):
        NetworkConfig(n_state=4, n_obs=2, gain_elements=(0, 3), odd_elements=(0,),
                      parity_state=0, measured_elements=(0,))


def test_config_with_rejects_unknown_fields():
    cfg = NetworkConfig(n_state=3, n_obs=1)
    assert cfg.with_(ticks=16).ticks == 16
    with pytest.raises(UserError, match="unknown config field 'tick'"):
        cfg.with_(tick=16)
