"""The built-in scenarios read from their model files (builtin/linear.toml, lorenz.toml)
give the data, the models and the fixed-point program of the paper's generators bit for
bit: the data against the generators written out here, independently of the files; the
program's host-trace words against digests recorded from those generators' programs."""
import hashlib
import json
import math

import numpy as np
import pytest

from spikekal.models.config import config_for
from spikekal.models.fixedpoint.golden import build_program, run_golden
from spikekal.models.scenarios import make
from spikekal.models.scenarios.noise import gaussian_draws, scheduled, step_schedule

SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0
A0 = np.array([[-SIGMA, SIGMA, 0.0], [RHO, -1.0, 0.0], [0.0, 0.0, -BETA]])
B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def linear_reference(seed, steps=3000, noise_step=False):
    """The paper's constant-velocity plane (eq. 11-12), written out."""
    rng, dt, a = np.random.default_rng(seed), 0.01, 2
    q, r = np.array([1.5, 1.75]), np.array([1.6, 1.45])
    F = np.eye(4)
    F[:2, 2:] = dt * np.eye(2)
    Q0 = np.zeros((4, 4))
    for i, qi in enumerate(q):
        Q0[i, i] = qi ** 2 * dt ** 3 / 3
        Q0[i, a + i] = Q0[a + i, i] = qi ** 2 * dt ** 2 / 2
        Q0[a + i, a + i] = qi ** 2 * dt
    R0 = np.diag(r ** 2)
    Q_true = scheduled(Q0, step_schedule(steps, noise_step, 0.5, 10.0))
    R_true = scheduled(R0, step_schedule(steps, noise_step, 0.5, 1.0))
    x = np.concatenate([3.0 * rng.standard_normal(a), 3.0 * rng.standard_normal(a)])
    w, v = gaussian_draws(rng, Q_true), gaussian_draws(rng, R_true)
    truth = np.empty((steps, 4))
    for t in range(steps):
        x = F @ x + w[t]
        truth[t] = x
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    return dict(Q=0.3 * Q0, R=3.0 * R0, Q_true=Q_true, R_true=R_true, x0=np.zeros(4),
                P0=np.diag([9.0] * 2 + [9.0] * 2), truth=truth, obs=truth @ H.T + v, H=H)


def lorenz_flow(x, dt, substeps):
    h = dt / substeps
    a, b, c = (float(v) for v in x)

    def field(a, b, c):
        return SIGMA * (b - a), a * (RHO - c) - b, a * b - BETA * c

    for _ in range(substeps):
        k1 = field(a, b, c)
        k2 = field(a + 0.5 * h * k1[0], b + 0.5 * h * k1[1], c + 0.5 * h * k1[2])
        k3 = field(a + 0.5 * h * k2[0], b + 0.5 * h * k2[1], c + 0.5 * h * k2[2])
        k4 = field(a + h * k3[0], b + h * k3[1], c + h * k3[2])
        a += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        b += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        c += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    return np.array([a, b, c])


def lorenz_reference(seed, steps=3000, noise_step=False):
    """The paper's Lorenz system (eq. 13), X1 observed, written out."""
    rng, dt = np.random.default_rng(seed), 0.01
    Q0, R0 = 0.18 ** 2 * np.eye(3), np.array([[0.45 ** 2]])
    Q_true = scheduled(Q0, step_schedule(steps, noise_step, 0.5, 10.0))
    R_true = scheduled(R0, step_schedule(steps, noise_step, 0.5, 1.0))
    x_init = np.ones(3)
    x = x_init + 1.0 * rng.standard_normal(3)
    w, v = gaussian_draws(rng, Q_true), gaussian_draws(rng, R_true)
    truth = np.empty((steps, 3))
    for t in range(steps):
        x = lorenz_flow(x, dt, 10) + w[t]
        truth[t] = x
    H = np.array([[1.0, 0.0, 0.0]])
    return dict(Q=0.3 * Q0, R=3.0 * R0, Q_true=Q_true, R_true=R_true, x0=x_init,
                P0=np.eye(3), truth=truth, obs=truth @ H.T + v, H=H)


def lorenz_functions(x, dt=0.01):
    """F(x) x by Horner, its exact Jacobian, and I + dt J_g(x)."""
    M = (A0 + x[0] * B) * dt
    F, dF = np.eye(3), np.zeros((3, 3))
    power, dpower = np.eye(3), np.zeros((3, 3))
    for j in range(1, 6):
        dpower = dpower @ M + power @ (B * dt)
        power = power @ M
        F += power * (1.0 / math.factorial(j))
        dF += dpower * (1.0 / math.factorial(j))
    G = np.eye(3)
    for j in range(5, 0, -1):
        G = np.eye(3) + (M @ G) / j
    J = F.copy()
    J[:, 0] += dF @ x
    x1, x2, x3 = x
    Jg = np.array([[-SIGMA, SIGMA, 0.0], [RHO - x3, -1.0, -x1], [x2, x1, -BETA]])
    return G @ x, J, np.eye(3) + dt * Jg


@pytest.mark.parametrize("name, reference", [("linear", linear_reference),
                                             ("lorenz", lorenz_reference)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_data_is_the_generators(name, reference, seed):
    steps = 3000 if seed == 0 else 600               # the noise step at 1500 or 300
    for step_variant in (False, True):
        scenario = make(name + ("-step" if step_variant else ""), seed, steps=steps)
        want = reference(seed, steps, noise_step=step_variant)
        for key, value in want.items():
            got = scenario.H if key == "H" else getattr(scenario, key)
            np.testing.assert_array_equal(got, value, err_msg=f"{scenario.name} {seed} {key}")
    assert scenario.reported == tuple(range(scenario.n)) and scenario.burn_in == 300


def test_the_lorenz_model_is_the_papers_taylor_series():
    model = make("lorenz", 0, steps=2).model
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = rng.uniform([-20, -25, 5], [20, 25, 45])
        f, J, Js = lorenz_functions(x)
        np.testing.assert_array_equal(model.f(x), f)
        np.testing.assert_array_equal(model.jacobian(x), J)
        np.testing.assert_array_equal(model.sensitivity_jacobian(x), Js)
    np.testing.assert_array_equal(make("linear", 0, steps=2).model.F,
                                  [[1, 0, 0.01, 0], [0, 1, 0, 0.01], [0, 0, 1, 0], [0, 0, 0, 1]])


@pytest.mark.parametrize("name, tuned", [
    ("linear", {"k_pem_mu": 10, "k_pem_ridge": 6, "pem_t0": 0, "k_pem_fall": 0}),
    ("lorenz", {"k_pem_mu": 6, "k_pem_ridge": 2, "pem_t0": 15, "k_pem_fall": 0}),
    ("uav", {"k_pem_mu": 8, "k_pem_ridge": 15, "pem_t0": 0, "k_pem_fall": 1}),
])
def test_the_tuned_constants_come_with_the_model(name, tuned):
    cfg = config_for(make(name, 0, steps=300))
    assert {k: getattr(cfg, k) for k in tuned} == tuned


# sha256 (first 32 hex digits) of the golden host-trace words of 200 steps, as the
# generators' programs wrote them
WORDS = {
    ("linear", 0, "spikekal"): "da0a5ef1e30cccbfc4fb87fd1c7259a6",
    ("linear", 0, "kf"): "e4f2916759814f1963dd703d6fa797bd",
    ("linear", 1, "spikekal"): "814bc9af7cea5dd6d2a583ed90ccf641",
    ("linear", 1, "kf"): "ea06429488a8921f92c2ed22d18e2fcf",
    ("linear", 2, "spikekal"): "084345d638fd88807626c513c03859e4",
    ("linear", 2, "kf"): "bd90834fb91009e0256b7378e796acd0",
    ("lorenz", 0, "spikekal"): "873aedd4771b6a173195ec553953eca7",
    ("lorenz", 0, "kf"): "1b0b237bb115f7af265c0468d45453e8",
    ("lorenz", 1, "spikekal"): "b7d4a7f2b734ce34703773f6d1809f6f",
    ("lorenz", 1, "kf"): "9e368752e907e849ceb0b1029602c61e",
    ("lorenz", 2, "spikekal"): "00148d7eb0fd7d7157f4009cfa3e118b",
    ("lorenz", 2, "kf"): "9f6b641e535c201ef381639980da9265",
}


@pytest.mark.parametrize("name, seed, variant", [
    key if key[1] == 0 else pytest.param(*key, marks=pytest.mark.slow) for key in sorted(WORDS)])
def test_the_fixed_point_words_are_the_generators_programs(name, seed, variant):
    words = run_golden(build_program(make(name, seed), variant=variant, steps=200)).words
    digest = hashlib.sha256(json.dumps(words).encode()).hexdigest()[:32]
    assert digest == WORDS[(name, seed, variant)], f"{name} seed {seed} {variant}"
