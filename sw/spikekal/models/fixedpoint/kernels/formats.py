"""The quantities of the program and the formats its constants are written in."""
from __future__ import annotations

import math


from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir

VARIANTS = ("spikekal", "kf")
AMPLITUDE_BITS = 7           # A_PLUS = a_plus 2^7 (the NFU's amplitudes are 8 bits)
ALPHA_RANGE = (-12, 8)       # read-out exponents an odd element can take
SINE_BITS = 29               # the polynomial of a sin/cos in u / (pi/2): |values| < 2
FACTOR_BITS = 20             # L of an LDL^T solve: |L_ij| <~ sqrt(b 2^k_ridge), < 2048


def quantities(cfg: NetworkConfig) -> dict[str, int]:
    """Quantity -> fraction bits (the report lines of fixed-point.md)."""
    return {"state": cfg.q_x, "covariance": cfg.q_p, "inverse": cfg.q_s, "adjugate": cfg.q_a,
            "gain": cfg.q_k,
            "model": cfg.q_f,
            "psi": cfg.q_psi, "normaliser": cfg.q_n, "nfu.v": cfg.q_v, "nfu.dec": cfg.q_dec,
            "nfu.reward": cfg.q_r, "gain.squares": cfg.q_sq, "sine": SINE_BITS,
            "factor": FACTOR_BITS,
            "reciprocal": 0, "integer": 0}


def to_fixed(value: float, q: int, what: str) -> int:
    """round(value 2^q) as a 32-bit word, or a ValueError naming ``what``."""
    return ir.check32(int(round(float(value) * 2.0 ** q)), f"{what} {value:g} at {q} fraction bits")


def alpha_of(size: float) -> int:
    """The read-out exponent: the smallest alpha with 2^alpha >= size (size > 0)."""
    return int(math.ceil(math.log2(max(size, 2.0 ** ALPHA_RANGE[0]))))


