"""A figure measured on this machine: what was measured, its unit, one sample per
repetition (so the spread shows beside the median)."""
from __future__ import annotations

import statistics
from typing import NamedTuple


class Measurement(NamedTuple):
    name: str
    unit: str
    samples: list[float]

    @property
    def median(self) -> float:
        return statistics.median(self.samples)
