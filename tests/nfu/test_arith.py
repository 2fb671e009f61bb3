"""NFU arithmetic helpers against hand-worked values: decay to zero, rounding shifts, 32-bit
views."""
import numpy as np
import pytest

from spikekal.machine.words import signed32
from spikekal.nfu.arith import clamp, leak, leak_inplace, rshr


@pytest.mark.parametrize("x, k, expected", [
    (1, 4, 0),                      # the smallest positive value decays to 0, no stall
    (15, 4, 14),                    # 15 - ceil(15/16)
    (16, 4, 15),
    (17, 4, 15),                    # 17 - ceil(17/16) = 17 - 2
    (-1, 4, 0),                     # -1 - floor(-1/16)
    (-17, 4, -15),                  # -17 - floor(-17/16) = -17 + 2
    (100, 1, 50),
    (101, 1, 50),                   # trunc(50.5)
    (-101, 1, -50),                 # trunc(-50.5)
    (0, 7, 0),
    (12345, 0, 0),                  # k = 0: no memory
    (-12345, 0, 0),
    ((1 << 23) - 1, 3, 7340031),    # trunc(8388607 * 7 / 8)
    (-(1 << 23), 3, -7340032),
    (65535, 15, 65533),             # 65535 - ceil(65535 / 32768)
])
def test_leak_hand_values(x, k, expected):
    assert leak(x, k) == expected


def test_leak_is_truncation_towards_zero_of_exact_decay():
    for k in range(9):
        for x in range(-700, 701):
            exact_num = x * ((1 << k) - 1)
            trunc = abs(exact_num) // (1 << k) * (1 if x >= 0 else -1)
            assert leak(x, k) == trunc, (x, k)


def test_leak_inplace_equals_leak_for_every_shift():
    """The golden model's multiply form, on int64 arrays up to 34-bit magnitudes, every k."""
    rng = np.random.default_rng(5)
    x = np.concatenate([np.arange(-1100, 1100), rng.integers(-(1 << 33), 1 << 33, 4000),
                        [(1 << 33) - 1, -(1 << 33), (1 << 31) - 1, -(1 << 31)]]).astype(np.int64)
    for k in range(16):
        got = x.copy()
        leak_inplace(got, np.int64((1 << k) - 1), np.int64(k), np.empty_like(x))
        want = [leak(int(v), k) for v in x]
        assert got.tolist() == want, f"k = {k}"


def test_leak_inplace_shift_per_row():
    x = np.array([[-17, 17, 0], [-101, 101, 5]], dtype=np.int64)
    k = np.array([[4], [1]], dtype=np.int64).repeat(3, axis=1)
    leak_inplace(x, (1 << k) - 1, k, np.empty_like(x))
    assert x.tolist() == [[-15, 15, 0], [-50, 50, 2]]


def test_leak_reaches_zero_where_plain_shift_stalls():
    for k in (1, 4, 8, 15):
        stalled = (1 << k) - 1
        assert stalled - (stalled >> k) == stalled          # the trap of x -= x >> k
        for start in (stalled, -stalled, 1 << (k + 2), -(1 << (k + 2)) + 3):
            x, steps = start, 0
            while x != 0:
                nxt = leak(x, k)
                assert abs(nxt) < abs(x) and (nxt == 0 or (nxt > 0) == (x > 0))
                x, steps = nxt, steps + 1
            assert steps <= abs(start)


def test_leak_vectorised_equals_scalar():
    rng = np.random.default_rng(7)
    x = rng.integers(-(1 << 23), 1 << 23, size=(4, 50))
    k = np.array([[0], [3], [9], [15]])
    got = leak(x, k)
    for r in range(4):
        for c in range(50):
            assert got[r, c] == leak(int(x[r, c]), int(k[r, 0])), (r, c)


@pytest.mark.parametrize("x, k, expected", [
    (5, 1, 3), (-5, 1, -2),         # ties towards +infinity
    (7, 2, 2), (6, 2, 2), (5, 2, 1),
    (-6, 2, -1), (-7, 2, -2), (-5, 2, -1),
    (40, 4, 3), (-40, 4, -2), (-1, 4, 0),
    (123, 0, 123), (-123, 0, -123),
    ((1 << 31) - 1, 31, 1), (-(1 << 31), 31, -1),
])
def test_rshr_hand_values(x, k, expected):
    assert rshr(x, k) == expected


def test_rshr_vectorised_equals_scalar():
    x = np.arange(-40, 41)
    for k in range(6):
        assert rshr(x, k).tolist() == [rshr(int(v), k) for v in x]


def test_sext32_and_clamp():
    assert signed32(0xFFFF_FFFF) == -1
    assert signed32(0x7FFF_FFFF) == (1 << 31) - 1
    assert signed32(0x8000_0000) == -(1 << 31)
    assert signed32(-5) == -5
    assert signed32(1 << 32 | 7) == 7
    assert clamp(5, 0, 3) == 3 and clamp(-5, 0, 3) == 0 and clamp(2, 0, 3) == 2
    assert clamp(1, 5, 3) == 3                      # min(max(x, lo), hi) when lo > hi
