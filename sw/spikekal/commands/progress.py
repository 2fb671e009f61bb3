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


class PointBar:
    """A progress bar on stderr for ``spikekal explore``: points done of the total (the
    resumed ones among them), failed, elapsed and the time left; rewritten in place on a
    terminal, at most one line every ``every`` seconds otherwise."""

    WIDTH = 24

    def __init__(self, title: str, every: float = 10.0):
        self.title, self.every, self.last = title, every, -every
        self.tty = sys.stderr.isatty()

    def __call__(self, p) -> None:
        now = time.monotonic()
        if not self.tty and now - self.last < self.every and p.done < p.total:
            return
        self.last = now
        filled = int(self.WIDTH * p.done / max(p.total, 1))
        bar = "#" * filled + "." * (self.WIDTH - filled)
        resumed = f", {p.resumed} resumed" if p.resumed else ""
        left = "" if p.left is None else f", about {_duration(p.left)} left"
        line = (f"{self.title}: [{bar}] {p.done}/{p.total} points{resumed}, {p.failed} failed, "
                f"{_duration(p.elapsed)}{left}")
        if self.tty:
            print("\r" + line + "\033[K", end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def done(self) -> None:
        if self.tty:
            print(file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``2 h 10 min``."""
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60} min"
