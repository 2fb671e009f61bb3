"""Error metrics of a filter run: per-state MSE/MAE, their spread over seeds, convergence time.

"After convergence" figures leave out a scenario's fixed ``burn_in`` steps (the same for
every method, so rows stay comparable); "final" figures cover the last quarter of the
run (well after the mid-run change of a ``-step`` scenario).

Convergence time (``convergence_steps``): with e(t) a state's squared error averaged over
seeds and L its mean over the last half of the run (the final level), the first step t at
which the trailing mean of e over the last ``window`` steps (fewer at the start) lies
within 10 % of L. From a large initial error that is the first time the error falls to 1.1
L; for an error that grows (a diverging filter) it is when the growth reaches its final
level. ``steps_to_level`` is the first step whose trailing mean is at most 1.1 x a given
level (the KF's final level); an error that starts below that level counts as there from
step 0.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

CONVERGENCE_WINDOW = 20     # steps in the trailing mean of the convergence test
CONVERGENCE_MARGIN = 0.10   # "within 10 % of its final level"


def run_errors(estimates: np.ndarray, truth: np.ndarray, reported) -> np.ndarray:
    """Estimation error of the reported states, T x k."""
    idx = list(reported)
    return estimates[:, idx] - truth[:, idx]


def run_summary(errors: np.ndarray, burn_in: int) -> dict[str, np.ndarray]:
    """Per-state MSE and MAE of one run: whole run, after ``burn_in`` steps, last quarter."""
    late = errors[burn_in:] if burn_in < len(errors) else errors[-1:]
    final = errors[-max(1, len(errors) // 4):]
    return {
        "mse": np.mean(errors ** 2, axis=0),
        "mae": np.mean(np.abs(errors), axis=0),
        "mse_after": np.mean(late ** 2, axis=0),
        "mae_after": np.mean(np.abs(late), axis=0),
        "mse_final": np.mean(final ** 2, axis=0),
    }


def over_seeds(summaries: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Mean of every per-run figure over seeds, plus ``<key>_std`` (population std)."""
    out = {}
    for key in summaries[0]:
        stacked = np.stack([s[key] for s in summaries])
        out[key] = stacked.mean(axis=0)
        out[key + "_std"] = stacked.std(axis=0)
    return out


def _trailing_mean(e: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` rows up to each row (fewer at the start), T x k."""
    T = e.shape[0]
    csum = np.vstack([np.zeros((1, e.shape[1])), np.cumsum(e, axis=0)])
    ends = np.arange(1, T + 1)
    starts = np.maximum(ends - window, 0)
    return (csum[ends] - csum[starts]) / (ends - starts)[:, None]


def _first(mask: np.ndarray) -> np.ndarray:
    """Per column, the first True row; -1 where there is none."""
    return np.where(mask.any(axis=0), mask.argmax(axis=0), -1)


def convergence_steps(squared_errors: np.ndarray, window: int = CONVERGENCE_WINDOW,
                      margin: float = CONVERGENCE_MARGIN) -> np.ndarray:
    """Per state (columns of the T x k seed-mean squared error), the convergence step;
    -1 if never."""
    e = np.asarray(squared_errors, dtype=float).reshape(len(squared_errors), -1)
    final = e[e.shape[0] // 2:].mean(axis=0)
    return _first(np.abs(_trailing_mean(e, window) - final) <= margin * final)


def steps_to_level(squared_errors: np.ndarray, level: ArrayLike, window: int = CONVERGENCE_WINDOW,
                   margin: float = CONVERGENCE_MARGIN) -> np.ndarray:
    """Per state, the first step whose trailing mean is at most (1 + margin) x ``level``
    (e.g. the KF's final level: how soon a method is as good as the KF); -1 if never."""
    e = np.asarray(squared_errors, dtype=float).reshape(len(squared_errors), -1)
    return _first(_trailing_mean(e, window) <= (1 + margin) * np.asarray(level, dtype=float))
