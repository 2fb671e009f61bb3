"""The NIS fit check and its chi-square quantiles."""
from __future__ import annotations

import numpy as np
import pytest

from spikekal.models.tracking.consistency import chi2_quantile, nis_check


def test_chi_square_quantiles():
    # exact values: chi2(2) is exponential with mean 2; tables for 1 and 3 dof
    assert chi2_quantile(0.95, 2) == pytest.approx(-2 * np.log(0.05), rel=1e-9)
    assert chi2_quantile(0.95, 1) == pytest.approx(3.841459, rel=1e-6)
    assert chi2_quantile(0.99, 3) == pytest.approx(11.344867, rel=1e-6)
    assert chi2_quantile(0.025, 1000) == pytest.approx(914.2572, rel=1e-3)


def test_white_innovations_pass_the_check_and_scaled_ones_do_not():
    e = np.random.default_rng(0).standard_normal((2000, 2))
    check = nis_check(np.sum(e * e, axis=1), e)
    assert check.consistent and abs(check.lag1) < check.lag1_bound
    assert 0.03 < check.share_above < 0.07
    assert not nis_check(4 * np.sum(e * e, axis=1), 2 * e).consistent
