"""RV32M on the ISS: multiply high halves by signedness, division by zero and overflow,
per the RISC-V unprivileged specification, chapter "M" (table of division corner cases)."""
import random

import pytest

from spikekal.engines.iss.alu import signed_divide
from spikekal.engines.iss.builder import Builder, execute

MIN = 0x8000_0000  # -2^31
ALL = 0xFFFF_FFFF  # -1 / 2^32 - 1


def r_type(op, a, b):
    m, outcome = execute(Builder().li("x5", a).li("x6", b).op(op, "x7", "x5", "x6").exit("zero"))
    assert outcome.reason == "exit", outcome
    return m.regs[7]


@pytest.mark.parametrize("op, a, b, expected", [
    ("mul", 3, 7, 21),
    ("mul", ALL, ALL, 1),                    # (-1) * (-1)
    ("mul", 0x1234_5678, 0x9ABC_DEF0, (0x1234_5678 * 0x9ABC_DEF0) & ALL),
    ("mul", MIN, 2, 0),
    # -1 * -1 = 1: high word 0 signed, but 0xFFFFFFFE for unsigned (2^32-1)^2.
    ("mulh", ALL, ALL, 0),
    ("mulhu", ALL, ALL, 0xFFFF_FFFE),
    ("mulhsu", ALL, ALL, ALL),               # -1 * (2^32 - 1) = -(2^32 - 1): high word -1
    # -2^31 * -2^31 = 2^62: high 0x40000000 signed; unsigned 2^31 * 2^31 = 2^62 too.
    ("mulh", MIN, MIN, 0x4000_0000),
    ("mulhu", MIN, MIN, 0x4000_0000),
    ("mulhsu", MIN, MIN, 0xC000_0000),       # -2^31 * 2^31 = -2^62
    ("mulh", MIN, 1, ALL),                   # -2^31: high word all ones
    ("mulh", 2, 3, 0),
    ("mulhsu", 2, ALL, 1),                   # 2 * (2^32 - 1) = 2^33 - 2
    ("mulhu", 0x8000_0001, 2, 1),
    ("mulh", 0x7FFF_FFFF, 0x7FFF_FFFF, 0x3FFF_FFFF),
])
def test_multiply(op, a, b, expected):
    assert r_type(op, a, b) == expected


@pytest.mark.parametrize("op, a, b, expected", [
    # ordinary, rounding towards zero, remainder takes the dividend's sign
    ("div", 7, 2, 3), ("rem", 7, 2, 1),
    ("div", (-7) & ALL, 2, (-3) & ALL), ("rem", (-7) & ALL, 2, (-1) & ALL),
    ("div", 7, (-2) & ALL, (-3) & ALL), ("rem", 7, (-2) & ALL, 1),
    ("div", (-7) & ALL, (-2) & ALL, 3), ("rem", (-7) & ALL, (-2) & ALL, (-1) & ALL),
    ("divu", 7, 2, 3), ("remu", 7, 2, 1),
    ("divu", ALL, 2, 0x7FFF_FFFF), ("remu", ALL, 2, 1),
    # division by zero: quotient all ones, remainder the dividend
    ("div", 42, 0, ALL), ("rem", 42, 0, 42),
    ("div", (-42) & ALL, 0, ALL), ("rem", (-42) & ALL, 0, (-42) & ALL),
    ("divu", 42, 0, ALL), ("remu", 42, 0, 42),
    ("divu", 0, 0, ALL), ("remu", 0, 0, 0),
    # signed overflow: -2^31 / -1 = -2^31, remainder 0
    ("div", MIN, ALL, MIN), ("rem", MIN, ALL, 0),
    # the same operands unsigned are an ordinary division
    ("divu", MIN, ALL, 0), ("remu", MIN, ALL, MIN),
])
def test_divide(op, a, b, expected):
    assert r_type(op, a, b) == expected


def test_signed_divide_identity_on_random_operands():
    """dividend = quotient * divisor + remainder with |rem| < |divisor| and sign of dividend."""
    seed = 20261213
    rng = random.Random(seed)
    for _ in range(2000):
        x, y = rng.getrandbits(32), rng.getrandbits(32) >> rng.randrange(32)
        if y == 0 or (x, y) == (MIN, ALL):
            continue
        q, r = signed_divide(x, y)
        sx, sy, sq, sr = ((v ^ MIN) - MIN for v in (x, y, q, r))
        assert sq * sy + sr == sx, f"seed {seed}: {x:#x} / {y:#x}"
        assert abs(sr) < abs(sy) and (sr == 0 or (sr < 0) == (sx < 0)), f"seed {seed}"


def test_rd_equal_to_source_registers():
    m, _ = execute(Builder().li("x5", 6).op("mul", "x5", "x5", "x5").op("div", "x5", "x5", "x5")
                   .exit("zero"))
    assert m.regs[5] == 1
