"""Print the real-track table of docs/real-tracks.md: every method of ``spikekal filter``
(its defaults: noise from the data) on every track of tracks/, against the raw
measurements. Run from the repository root: ``python tracks/table.py``."""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from build import TRACKS  # noqa: E402

from spikekal.real_tracks import markdown_table, measure  # noqa: E402


def main() -> None:
    for held_out in (False, True):
        names = [t.name for t in TRACKS if t.held_out == held_out]
        results = {name: measure(HERE / f"{name}.csv") for name in names}
        print(markdown_table(results))
        print()


if __name__ == "__main__":
    main()
