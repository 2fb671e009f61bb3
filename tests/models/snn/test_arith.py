"""Power-of-two decay arithmetic against hand-worked values, including the
``x -= x >> k`` stall that the integer form (``spikekal.nfu.arith.leak``) avoids."""
import numpy as np

from spikekal.nfu.arith import leak
from spikekal.models.snn.arith import leak_factor


def test_float_retention_is_one_minus_two_to_minus_k():
    assert leak_factor(3) == 0.875
    assert leak_factor(1) == 0.5
    assert leak_factor(4) == 15 / 16


def test_plain_shift_stalls_at_two_to_k_minus_one_for_positive_values():
    x = np.array([7, 8, -7], dtype=np.int64)
    # 7 >> 3 == 0: 7 never decays; 8 -> 7 and then stalls; -7 >> 3 == -1 keeps decaying
    np.testing.assert_array_equal(x - (x >> 3), [7, 7, -6])


def test_integer_leak_reaches_zero_from_both_signs():
    # hand-worked: 7 - ceil(7/8) = 6, 100 - ceil(100/8) = 87, -7 - floor(-7/8) = -6, 1 -> 0
    x = np.array([7, 100, -7, 1, -1, 0], dtype=np.int64)
    np.testing.assert_array_equal(leak(x, 3), [6, 87, -6, 0, 0, 0])
    for start in (1000, -1000, 7, -7):
        v = start
        for _ in range(200):
            v = leak(v, 3)
        assert v == 0, start


def test_integer_leak_stays_within_one_lsb_per_step_of_the_float_decay():
    x, f = 1 << 20, float(1 << 20)
    for step in range(1, 40):
        x, f = leak(x, 4), f * leak_factor(4)
        assert f - step <= x <= f, step
