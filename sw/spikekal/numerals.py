"""The numbers a user writes: read one way by every command (ASCII, no digit separators),
and the range of magnitudes the filters take.

Python's ``int`` and ``float`` also read ``1_000`` and the digits of other scripts
(``١٢``, the full-width forms, and ``int`` even some that ``str.isdigit`` calls digits but
refuses, such as ``²``). No CSV reader of a spreadsheet or of NumPy, and no assembler,
takes those as numbers, so here they are not numbers either: an option, a CSV cell, a
trace field or a RAM size holding one is refused like any other word. The dispatcher
(``spikekal.commands.cli``) gives every ``type=int``/``type=float`` option these parsers, so
command modules keep writing ``type=int``.
"""
from __future__ import annotations


def plain(text: str) -> bool:
    """Whether ``text`` may be a number at all: ASCII, without ``_`` separators."""
    return text.isascii() and "_" not in text


def to_int(text: str, base: int = 10) -> int:
    """``int(text, base)`` for plain text; ValueError otherwise (as ``int`` raises)."""
    if not plain(text):
        raise ValueError(f"not a plain ASCII number: {text!r}")
    return int(text, base)


def to_float(text: str) -> float:
    """``float(text)`` for plain text (``inf`` and ``nan`` included: callers check the
    range); ValueError otherwise."""
    if not plain(text):
        raise ValueError(f"not a plain ASCII number: {text!r}")
    return float(text)


def decimal_digits(text: str) -> bool:
    """Whether ``text`` is one or more ASCII decimal digits (``str.isdigit`` also takes
    ``²`` and other scripts' digits)."""
    return text.isascii() and text.isdigit()


# The filters' covariances square the data and some filters square those: past these
# magnitudes (data, time steps, noise levels) the fourth powers leave the float range.
LARGEST, SMALLEST = 1e75, 1e-75


def in_range(value: float, zero: bool = False) -> bool:
    """Whether ``value`` is finite with a magnitude within SMALLEST..LARGEST (or, with
    ``zero``, exactly 0)."""
    return (zero and value == 0) or SMALLEST <= abs(value) <= LARGEST
