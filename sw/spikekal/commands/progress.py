"""Progress of long commands on standard error: a line per stage, or a counter of runs
that rewrites its line on a terminal."""
from __future__ import annotations

import sys
import time


class StageLines:
    """One status line per stage on stderr: ``title: text``."""

    def __init__(self, title: str):
        self.title, self.start = title, time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"{self.title}: {text}", file=sys.stderr, flush=True)

    def done(self) -> None:
        self(f"done in {time.monotonic() - self.start:.1f} s")


class RunCounter:
    """One status line on stderr: runs done of ``total``, the last one, elapsed time; on a
    terminal the line is rewritten in place."""

    def __init__(self, title: str, total: int):
        self.title, self.total, self.start, self.count = title, total, time.monotonic(), 0
        self.tty = sys.stderr.isatty()

    def _print(self, line: str, final: bool = False) -> None:
        if self.tty:
            print("\r" + line + ("\n" if final else ""), end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def step(self, what: str) -> None:
        self.count += 1
        self._print(f"{self.title}: {self.count}/{self.total} runs ({what}), "
                    f"{time.monotonic() - self.start:.0f} s")

    def part_done(self, name: str, seconds: float) -> None:
        self._print(f"{self.title}: {name} done in {seconds:.1f} s", final=True)

    def done(self) -> None:
        print(f"{self.title}: {self.total} runs in {time.monotonic() - self.start:.1f} s",
              file=sys.stderr)
