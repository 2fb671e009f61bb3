"""The latency model: table formulas equal the executable functions; hand values per LANES."""
import re
from fractions import Fraction

import pytest

from spikekal.isa.table import NFU
from spikekal.nfu import latency


def _eval_formula(formula: str, lanes: int, **counts: int) -> int:
    """Evaluate a table formula exactly with rational arithmetic (independent of latency.py)."""
    assert re.fullmatch(r"[0-9a-zA-Z_+*/() ]+", formula), formula
    names: dict[str, object] = {k: Fraction(v) for k, v in counts.items()}
    names["LANES"] = Fraction(lanes)
    names["ceil"] = lambda q: -(-q.numerator // q.denominator)
    value = eval(formula, {"__builtins__": {}}, names)  # our own table strings
    assert Fraction(value).denominator == 1
    return int(value)


@pytest.mark.parametrize("row", NFU, ids=lambda r: r.name)
def test_table_formula_equals_function(row):
    for lanes in (1, 2, 4, 8):
        for n, pre, post, spikes in ((0, 0, 0, 0), (1, 1, 1, 1), (14, 6, 8, 3), (32, 32, 32, 32),
                                     (7, 5, 3, 2), (9, 17, 9, 0)):
            counts = dict(n=n, pre=pre, post=post, spikes=spikes)
            assert latency.cycles(row.name, lanes, **counts) == _eval_formula(
                row.extra["latency"], lanes, **counts), (row.name, lanes, counts)


@pytest.mark.parametrize("lanes, tick14, prop_3spikes_8post, elig_6x8, reward_6pre, clear_14", [
    (1, 20, 27, 53, 11, 16),
    (2, 13, 15, 29, 8, 9),
    (4, 10, 9, 17, 7, 6),
    (8, 8, 6, 11, 6, 4),
])
def test_hand_values(lanes, tick14, prop_3spikes_8post, elig_6x8, reward_6pre, clear_14):
    assert latency.cycles("nfu.tick", lanes, n=14) == tick14
    assert latency.cycles("nfu.prop", lanes, post=8, spikes=3) == prop_3spikes_8post
    assert latency.cycles("nfu.elig", lanes, pre=6, post=8) == elig_6x8
    assert latency.cycles("nfu.reward", lanes, pre=6) == reward_6pre
    assert latency.cycles("nfu.clear", lanes, n=14) == clear_14
    assert latency.cycles("nfu.prop", lanes, post=8, spikes=0) == 3      # empty mask
    assert latency.cycles("nfu.get.v", lanes) == 3
    assert latency.cycles("nfu.cfgr", lanes) == 2
    assert latency.cycles("nfu.set.e", lanes) == 1
    assert latency.cycles("nfu.cfgw", lanes) == 1


def test_unknown_name():
    with pytest.raises(KeyError):
        latency.cycles("nfu.bogus", 1)
