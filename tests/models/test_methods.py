"""The accuracy targets of Spike-Kal on the reported seeds 0-9 (slow: about 2 minutes on
two cores). The constants were tuned on seeds 100-109 (docs/spikekal.md)."""
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from spikekal.analysis import metrics
from spikekal.models.filters.base import run_filter
from spikekal.models.methods import methods_for
from spikekal.models.scenarios import make

SEEDS = range(10)
ROWS = ("KF", "Oracle KF", "SNN Kalman", "Spike-Kal", "Spike-Kal (decoder only)")


def _one(task):
    name, seed = task
    scenario = make(name, seed)
    out = {}
    for method, factory in methods_for(scenario).items():
        row = method.replace("EKF", "KF")
        if row in ROWS:
            est, _ = run_filter(factory(scenario), scenario)
            err = metrics.run_errors(est, scenario.truth, scenario.reported)
            out[row] = (err ** 2).mean(axis=0), err ** 2
    return out


@pytest.fixture(scope="module")
def mse():
    """Per scenario and row: per-seed MSE (seeds x states) and the seed-mean squared error
    per step (T x states)."""
    tasks = [(name, seed) for name in ("linear", "lorenz", "uav") for seed in SEEDS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_one, tasks))
    table = {}
    for (name, _), result in zip(tasks, results, strict=True):
        for row, (per_seed, per_step) in result.items():
            entry = table.setdefault(name, {}).setdefault(row, [[], []])
            entry[0].append(per_seed)
            entry[1].append(per_step)
    return {name: {row: (np.array(a), np.mean(b, axis=0)) for row, (a, b) in rows.items()}
            for name, rows in table.items()}


def _mean(mse, name, row):
    return mse[name][row][0].mean(axis=0)


@pytest.mark.slow
def test_linear(mse):
    kf, oracle, sk = (_mean(mse, "linear", r) for r in ("KF", "Oracle KF", "Spike-Kal"))
    assert (sk[:2] <= 0.85 * kf[:2]).all() and (sk[:2] <= 1.12 * oracle[:2]).all(), (sk, kf, oracle)
    assert (sk[2:] <= 1.05 * kf[2:]).all(), (sk, kf)


@pytest.mark.slow
def test_lorenz(mse):
    ekf, oracle, sk, dec = (_mean(mse, "lorenz", r) for r in
                            ("KF", "Oracle KF", "Spike-Kal", "Spike-Kal (decoder only)"))
    assert (sk[:2] <= 0.82 * ekf[:2]).all() and sk[2] <= 0.95 * ekf[2], (sk, ekf)
    assert (sk <= 1.15 * oracle).all(), (sk, oracle)
    assert sk[2] <= 0.96 * dec[2], (sk, dec)
    lorenz = mse["lorenz"]
    wins = (lorenz["Spike-Kal"][0][:, 2] < lorenz["Spike-Kal (decoder only)"][0][:, 2]).sum()
    assert wins >= 8, wins


@pytest.mark.slow
def test_uav(mse):
    kf, oracle, sk = (_mean(mse, "uav", r) for r in ("KF", "Oracle KF", "Spike-Kal"))
    assert (sk <= 0.93 * kf).all() and (sk <= 1.10 * oracle).all(), (sk, kf, oracle)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "lorenz", "uav"])
def test_below_snn_kalman_and_as_fast_as_the_kalman_filter(mse, name):
    assert (_mean(mse, name, "Spike-Kal") < _mean(mse, name, "SNN Kalman")).all()
    per_step_kf, per_step_sk = mse[name]["KF"][1], mse[name]["Spike-Kal"][1]
    level = per_step_kf[len(per_step_kf) // 2:].mean(axis=0)
    kf_steps = metrics.steps_to_level(per_step_kf, level).max()
    sk_steps = metrics.steps_to_level(per_step_sk, level)
    assert (sk_steps >= 0).all() and sk_steps.max() <= kf_steps, (sk_steps, kf_steps)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear-step", "uav-step"])
def test_after_a_noise_change_spikekal_ends_closer_to_the_oracle_than_the_kf(name):
    from spikekal.models.filters.kalman import make_kf, make_oracle
    from spikekal.models.filters.spikekal import make_spikekal

    def last_quarter(factory):
        out = []
        for seed in (0, 1, 2):
            scenario = make(name, seed)
            est, _ = run_filter(factory(scenario), scenario)
            err = metrics.run_errors(est, scenario.truth, scenario.reported) ** 2
            out.append(err[-len(err) // 4:].mean(axis=0))
        return np.mean(out, axis=0)

    kf, oracle, sk = last_quarter(make_kf), last_quarter(make_oracle), last_quarter(make_spikekal)
    assert (np.abs(sk - oracle) < np.abs(kf - oracle)).all(), (sk, kf, oracle)
