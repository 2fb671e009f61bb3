"""The NFU latency model: cycles per operation from LANES and its effective counts.

These functions are the executable form of the ``extra["latency"]`` formulas
in the ISA table (a test checks they agree). Counts are those the operation
really processes after out-of-range clipping: ``n`` neurons, a layer's ``pre``
and ``post`` counts, and ``spikes`` (mask bits inside the layer).
"""
from __future__ import annotations

from spikekal.isa.table import BY_NAME


def ceil_div(a: int, b: int) -> int:
    """ceil(a / b) for a >= 0, b > 0."""
    return -(-a // b)


# cycles of an operation with steps beside its steps (one a cycle): the issue, SETUP and
# the pipeline's stages up to the one that writes (docs/hardware.md, "Architecture")
OVERHEAD = {"tick": 6, "prop": 3, "elig": 5, "reward": 5, "clear": 2}


def tick(lanes: int, n: int) -> int:
    return OVERHEAD["tick"] + ceil_div(n, lanes)


def prop(lanes: int, post: int, spikes: int) -> int:
    return OVERHEAD["prop"] + spikes * ceil_div(post, lanes)


def elig(lanes: int, pre: int, post: int) -> int:
    return OVERHEAD["elig"] + pre * ceil_div(post, lanes)


def reward(lanes: int, pre: int) -> int:
    return OVERHEAD["reward"] + ceil_div(pre, lanes)


def clear(lanes: int, n: int) -> int:
    return OVERHEAD["clear"] + ceil_div(n, lanes)


# the operations (``table.NFU_OPS``) of fixed latency
SINGLE = {"get_n": 3, "set_n": 1, "get_s": 3, "set_s": 1, "inject": 1, "cfgr": 2, "cfgw": 1}


def cycles(name: str, lanes: int, n: int = 0, pre: int = 0, post: int = 0,
           spikes: int = 0) -> int:
    """Latency of NFU instruction ``name`` (e.g. 'nfu.prop') with these effective counts."""
    row = BY_NAME.get(name)
    if row is None or row.unit != "nfu":
        raise KeyError(name)
    op = row.extra["op"]
    if op == "tick":
        return tick(lanes, n)
    if op == "prop":
        return prop(lanes, post, spikes)
    if op == "elig":
        return elig(lanes, pre, post)
    if op == "reward":
        return reward(lanes, pre)
    if op == "clear":
        return clear(lanes, n)
    return SINGLE[op]
