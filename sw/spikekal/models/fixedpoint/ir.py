"""The fixed-point program: Spike-Kal in integers as a list of operations on named
32-bit words, written once and given two meanings.

``spikekal.models.fixedpoint.executor`` runs it in Python (the golden model);
``spikekal.compiler.codegen`` turns the same list into RV32IM + Xnfu assembly. So the
firmware computes exactly what the golden model computes, operation for operation,
and the kernels that build the program (``spikekal.models.fixedpoint.kernels``) are the one
description of the integer algorithm.

Every variable is a signed 32-bit word with a *quantity* (its format and the name its
range and saturations are reported under, ``fixed-point.md``). The operations:

- ``Dot``: ``dst = sat32(rshr(base * 2^shift + sum +-a_i b_i, s))`` with 64-bit products
  and sum (a term ``(a, b, -1)`` is subtracted), ``s = shift`` (+ the value of
  ``shift_var``), ``rshr`` rounding to nearest, ties up (a negative s shifts left).
  Copies, sums, scalings and dot products are all Dots.
- ``Clamp``, ``Select``, ``Compare``, ``Abs``: the usual, on 32-bit words.
- ``Bitlen``: the bit length of a positive word (0 for a word <= 0).
- ``Pow2Exp``: the power of two nearest a positive word, ``bitlen(a) - 1`` plus the bit
  after the leading one (so [2^b, 1.5 2^b) gives b); ``POW2_NONE`` for a word <= 0.
- ``Recip``: ``r = floor(2^30 / m)`` with ``m = a >> e`` (or ``a << -e``) the top 15 bits
  of ``a > 0`` and ``e = bitlen(a) - 15``: 1/a ~ r 2^-(30 + e). One division.
- ``If``: structured branch on a word being nonzero.
- ``Nfu``: one Xnfu instruction (the golden NFU semantics).
- ``Emit``: one word to the host trace port. ``LoadObs``: the step's observation row.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from spikekal.models.config import NetworkConfig
    from spikekal.nfu.config import NFUConfig

INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1


class RangeError(ValueError):
    """A value of the scenario that no 32-bit fixed-point word holds (a constant too large
    or too small for its format): the scenario does not fit the fixed-point Spike-Kal."""


@dataclass(frozen=True)
class Var:
    """A named 32-bit word; ``quantity`` names its format and its report line."""

    name: str
    quantity: str
    index: int                       # slot in the program's word array

    def __repr__(self) -> str:
        return self.name


Operand = Var | int                  # an int is a compile-time constant (32-bit)


@dataclass(frozen=True)
class Dot:
    dst: Var
    terms: tuple[tuple, ...]          # (a, b) or (a, b, -1)
    shift: int = 0
    base: Var | None = None
    shift_var: Var | None = None


@dataclass(frozen=True)
class Clamp:
    dst: Var
    a: Operand
    lo: Operand
    hi: Operand


@dataclass(frozen=True)
class Select:
    dst: Var
    cond: Var
    a: Operand
    b: Operand


RELATIONS = ("lt", "le", "gt", "ge", "eq", "ne")


@dataclass(frozen=True)
class Compare:
    dst: Var
    a: Operand
    relation: str
    b: Operand


@dataclass(frozen=True)
class Abs:
    dst: Var
    a: Var


@dataclass(frozen=True)
class Bitlen:
    dst: Var
    a: Var


POW2_NONE = -1000        # Pow2Exp of a word <= 0


@dataclass(frozen=True)
class Pow2Exp:
    dst: Var
    a: Var


@dataclass(frozen=True)
class Recip:
    dst: Var
    exponent: Var
    a: Var


@dataclass
class If:
    cond: Var
    then: list = field(default_factory=list)
    orelse: list = field(default_factory=list)


@dataclass(frozen=True)
class Nfu:
    """One Xnfu instruction: ``name`` its mnemonic, ``imm`` the register index of
    nfu.cfgr / nfu.cfgw."""

    name: str
    rd: Var | None
    rs1: Operand = 0
    rs2: Operand = 0
    imm: int = 0


@dataclass(frozen=True)
class Emit:
    a: Operand


@dataclass(frozen=True)
class Profile:
    """Where the firmware records its cycle and instruction counters (``tag``); the
    golden model has no clock, so it does nothing here."""

    tag: str


@dataclass(frozen=True)
class Mark:
    """A named place in the step (a global label ``fx_<name>`` in the firmware), so a
    commit trace can be cut into the code's parts; the golden model does nothing here."""

    name: str


@dataclass(frozen=True)
class LoadObs:
    """The observation row of the current step into ``dst`` (m words, in the state's
    format); ``missing`` = 1 for a missed frame (its row holds zeros), else 0."""

    dst: tuple[Var, ...]
    missing: Var


Op = (Dot | Clamp | Select | Compare | Abs | Bitlen | Pow2Exp | Recip | If | Nfu | Emit | Profile
      | LoadObs)


@dataclass
class IntProgram:
    """``init`` runs once, ``step`` once per observation row, ``final`` once at the end.
    ``values`` holds every variable's initial value (constants of the model included)."""

    variables: list[Var] = field(default_factory=list)
    values: list[int] = field(default_factory=list)
    init: list = field(default_factory=list)
    step: list = field(default_factory=list)
    final: list = field(default_factory=list)
    quantities: dict[str, int] = field(default_factory=dict)   # quantity -> fraction bits
    steps: int = 0
    obs: list = field(default_factory=list)                    # rows of m ints, None = missed
    # what it computes, for whoever runs, lowers or decodes it
    config: NetworkConfig | None = None     # the network configuration it was built from
    nfu: NFUConfig | None = None            # the NFU it was built for (sizes and widths)
    shape: tuple[int, int] = (0, 0)         # (n states, m observations)
    variant: str = "spikekal"               # spikekal, or kf: the teacher KF/EKF alone

    def var(self, name: str, quantity: str, value: int = 0) -> Var:
        if quantity not in self.quantities:
            raise ValueError(f"unknown quantity {quantity!r}")
        v = Var(name, quantity, len(self.variables))
        self.variables.append(v)
        self.values.append(check32(value, name))
        return v


def check32(value: int, what: str) -> int:
    """``value`` if it is a signed 32-bit integer, else a RangeError naming ``what``."""
    if not isinstance(value, int) or not INT32_MIN <= value <= INT32_MAX:
        shown = f"{value:.3g}" if isinstance(value, int) and abs(value) >= 1 << 40 else repr(value)
        raise RangeError(f"{what} = {shown} is not a 32-bit integer")
    return value


def walk(ops):
    """Every operation of a block, entering If branches (for analyses of a program)."""
    for op in ops:
        yield op
        if isinstance(op, If):
            yield from walk(op.then)
            yield from walk(op.orelse)
