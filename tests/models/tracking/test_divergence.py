"""When a filter's estimates count as diverged."""
from __future__ import annotations

import numpy as np

from spikekal.models.tracking.divergence import diverged_at


def test_divergence_is_the_first_step_out_of_range():
    obs = np.array([[0.0], [1.0], [2.0], [3.0]])
    H, R = np.array([[1.0, 0.0]]), np.array([[0.01]])
    est = np.array([[0.0, 1.0], [1.0, 1.0], [2e253, 1.0], [np.nan, 1.0]])
    assert diverged_at(est, obs, H, R) == 2
    assert diverged_at(est[:2], obs, H, R) is None
