"""Metrics against hand-computed values and closed-form convergence times."""
import math

import numpy as np

from spikekal.analysis.metrics import (convergence_steps, over_seeds, run_errors, run_summary,
                                       steps_to_level)


def test_run_summary_by_hand():
    est = np.array([[1.0, 0.0], [2.0, 1.0], [3.0, 5.0], [4.0, 3.0]])
    truth = np.array([[0.0, 0.0], [2.0, 3.0], [1.0, 5.0], [4.0, 4.0]])
    err = run_errors(est, truth, (1, 0))       # columns in reported order
    np.testing.assert_array_equal(err, [[0, 1], [-2, 0], [0, 2], [-1, 0]])
    s = run_summary(err, burn_in=2)
    np.testing.assert_allclose(s["mse"], [5 / 4, 5 / 4])
    np.testing.assert_allclose(s["mae"], [3 / 4, 3 / 4])
    np.testing.assert_allclose(s["mse_after"], [1 / 2, 2])
    np.testing.assert_allclose(s["mae_after"], [1 / 2, 1])
    np.testing.assert_allclose(s["mse_final"], [1, 0])   # last quarter = last row


def test_over_seeds_mean_and_population_std():
    runs = [{"mse": np.array([1.0, 2.0])}, {"mse": np.array([3.0, 2.0])}]
    out = over_seeds(runs)
    np.testing.assert_allclose(out["mse"], [2, 2])
    np.testing.assert_allclose(out["mse_std"], [1, 0])


def test_convergence_of_an_exponential_decay():
    # e(t) = 1 + 99 exp(-t/10): within 10 % of the final level 1 when 99 exp(-t/10) <= 0.1,
    # i.e. t >= 10 ln(990) = 68.98, so step 69 (window 1 = no smoothing).
    t = np.arange(2000)
    e = 1 + 99 * np.exp(-t / 10)
    assert convergence_steps(e, window=1)[0] == math.ceil(10 * math.log(990))


def test_convergence_of_a_growing_error():
    # e(t) = t: final level (mean of the last half) = 1499.5 for T = 2000; within 10 %
    # from t >= 0.9 * 1499.5 = 1349.55, so step 1350.
    e = np.arange(2000.0)
    assert convergence_steps(e, window=1)[0] == 1350


def test_convergence_window_smooths_and_columns_are_separate():
    e = np.ones((400, 2))
    e[:100, 1] = 50.0                # second state: 100 steps of large error
    steps = convergence_steps(e, window=20)
    # trailing mean of 20 steps drops within 10 % once at most one step of 50 is in it:
    # (50 + 19) / 20 = 3.45 > 1.1, so only windows fully past step 99, i.e. step 119.
    assert steps[0] == 0 and steps[1] == 119


def test_never_within_the_band_is_minus_one():
    # Alternating 0, 2: final level 1, every single step 100 % away from it.
    e = np.tile([0.0, 2.0], 200)
    assert convergence_steps(e, window=1)[0] == -1
    assert convergence_steps(e, window=2)[0] == 1      # pairs average exactly 1


def test_steps_to_a_given_level():
    # e(t) = 1 + 99 exp(-t/10) reaches 1.1 x 2 = 2.2 when 99 exp(-t/10) <= 1.2:
    # t >= 10 ln(82.5) = 44.13, so step 45; a level below the floor is never reached.
    e = 1 + 99 * np.exp(-np.arange(1000) / 10)
    assert steps_to_level(e, [2.0], window=1)[0] == math.ceil(10 * math.log(99 / 1.2))
    assert steps_to_level(e, [0.5], window=1)[0] == -1
