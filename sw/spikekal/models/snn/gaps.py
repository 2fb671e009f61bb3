"""Gap classes (``NetworkConfig.gap_classes``; docs/spikekal.md, "Gap classes"): the
decoder constants as a table over the class of the gap before an observation.

A recorded track's fixes come after gaps of every length (a glider's every 4-8 s on a
1 s grid, with pauses of minutes), and the gain that suits the step after one missed
frame does not suit the step after a hundred: the KF's gain grows with its covariance
across the gap. An observed step after g missed frames is of class
min(floor(log2(g + 1)), gap_classes - 1); each class has its own decoder constants
(the network's part is shared) and its own box. In the teacher phase a class's
constants follow the teacher at its steps; after it the prediction-error step of the
step's class moves every class's constants alike (the adaptation has one gradient, not
one per class)."""
from __future__ import annotations

import numpy as np

from spikekal.models.config import NetworkConfig


def gap_class(gap: int, classes: int) -> int:
    """min(floor(log2(gap + 1)), classes - 1): 0 for a step after an observed one."""
    return min((gap + 1).bit_length() - 1, classes - 1)


def nearest_seen(seen: np.ndarray) -> list[int]:
    """Per class, itself if seen, else the nearest seen class (the lower one of two as
    near); every class is its own when none is seen."""
    known = np.flatnonzero(seen)
    if len(known) == 0:
        return list(range(len(seen)))
    return [c if seen[c] else int(known[np.argmin(np.abs(known - c))]) for c in range(len(seen))]


class GapTable:
    """The constants (parity frame), the teacher's last gain and the box of every class."""

    def __init__(self, cfg: NetworkConfig, outputs: int):
        self.cfg = cfg
        classes = cfg.gap_classes
        self.constants = np.zeros((classes, outputs))
        self.last = np.zeros((classes, outputs))      # the teacher's last gain (parity frame)
        self.seen = np.zeros(classes, dtype=bool)
        self.boxes: list[tuple[np.ndarray, np.ndarray]] = []

    def teach(self, live: np.ndarray, error: np.ndarray, learns: np.ndarray, k: int) -> None:
        """A teacher step of class k > 0: its constants take the gain error whole at the
        class's first step, a share of 2^-k_lr_gap from then on (``learns``: the outputs
        that have a constant)."""
        rate = 2.0 ** -self.cfg.k_lr_gap if self.seen[k] else 1.0
        live += rate * error * learns

    def record(self, k: int, gain: np.ndarray) -> None:
        """After a teacher step of class k: the teacher's gain (parity frame) is its last."""
        self.last[k] = gain
        self.seen[k] = True

    def finish(self, box_around) -> None:
        """The end of the teacher phase: a class that had no teacher step takes the
        nearest one's constants and last gain; every class gets its box."""
        source = nearest_seen(self.seen)
        self.constants = self.constants[source]
        self.last = self.last[source]
        self.boxes = [box_around(gain) for gain in self.last]

    def spread(self, k: int, change: np.ndarray, share: np.ndarray) -> None:
        """The adaptation stepped class k's constants by ``change`` (before their box):
        every other class's take the step where it is nonzero, each kept in its box
        (``share``: the network's part of the gain, which the box bounds with it)."""
        moved = change != 0
        for other in range(len(self.constants)):
            if other == k:
                continue
            row = self.constants[other]
            lo, hi = self.boxes[other]
            row[moved] = np.clip(row[moved] + change[moved], (lo - share)[moved],
                                 (hi - share)[moved])
