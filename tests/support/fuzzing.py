"""What every fuzz target shares: example budgets, deterministic settings, and the checks
that a run ended as documented (docs/robustness.md).

Each target runs three times: a few hundred examples in the default suite, more under
``-m slow`` (CI), 20,000 under ``-m soak`` (too long for CI; docs/robustness.md gives
the command). Every run has a fixed seed (from the target's name and budget) and no
example database, so it is the same everywhere; a failure prints the example, and
the examples that found bugs are kept as explicit regression cases.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import resource
import sys
import time
import tracemalloc
import zlib
from typing import Any

import pytest
from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

from spikekal.commands.cli import main

# Hypothesis keeps working files even without an example database: in the user's
# cache folder, not in the tree.
set_hypothesis_home_dir(os.path.join(os.environ.get("XDG_CACHE_HOME")
                                     or os.path.expanduser("~/.cache"), "spikekal", "hypothesis"))

DEFAULT, SOAK = 200, 20_000
# Every example must end within these, whatever it holds.
MAX_SECONDS = 30.0
MAX_PEAK_BYTES = 256 << 20

_COMMON: dict[str, Any] = dict(database=None, deadline=None, print_blob=True,
                               suppress_health_check=list(HealthCheck))


def budgets(slow: int, default: int = DEFAULT, soak: int = SOAK):
    """``pytest.mark.parametrize`` over (examples, marks) for the three suites (a target
    whose examples take seconds each has a smaller soak)."""
    return pytest.mark.parametrize("examples", [
        pytest.param(default, id="default"),
        pytest.param(slow, id="slow", marks=pytest.mark.slow),
        pytest.param(soak, id="soak", marks=pytest.mark.soak),
    ])


def run_property(name: str, examples: int, strategy, check, regressions=()) -> None:
    """Run ``check(value)`` on each of ``regressions`` (values that once found a bug, as
    hypothesis ``@example``s) and on ``examples`` values drawn from ``strategy`` (seed:
    ``name`` and ``examples``)."""
    from hypothesis import example, given, seed

    def body(value):
        bounded(check, value)
    prop = given(strategy)(body)
    for value in regressions:
        prop = example(value)(prop)
    prop = settings(max_examples=examples, **_COMMON)(prop)
    seed(zlib.crc32(f"{name}/{examples}".encode()))(prop)()


# Python's allocations are traced on one example in TRACED_EVERY, chosen by the example's
# own hash so a failure reproduces (tracing makes a run about seven times slower); every
# example is held to the process's peak resident size.
TRACED_EVERY = 8


def bounded(check, *args):
    """``check(*args)``, asserting it took under MAX_SECONDS and MAX_PEAK_BYTES (traced
    allocations on one call in TRACED_EVERY, growth of the peak resident size on all)."""
    traced = zlib.crc32(repr(args).encode("utf-8", "surrogateescape")) % TRACED_EVERY == 0
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss << 10
    if traced:
        tracemalloc.start()
    start = time.monotonic()
    try:
        result = check(*args)
        peak = tracemalloc.get_traced_memory()[1] if traced else 0
    finally:
        if traced:
            tracemalloc.stop()
    elapsed = time.monotonic() - start
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss << 10) - rss_before
    assert elapsed < MAX_SECONDS, f"took {elapsed:.1f} s"
    assert peak < MAX_PEAK_BYTES, f"peak traced memory {peak >> 20} MiB"
    assert grown < MAX_PEAK_BYTES, f"peak resident size grew by {grown >> 20} MiB"
    return result


def cli(argv, stdin: bytes = b"", closed_stdout: bool = False) -> tuple[int, bytes, str]:
    """(status, stdout bytes, stderr text) of ``spikekal ARGV`` run in this process; with
    ``closed_stdout`` standard output is a pipe whose reader has gone (nothing is read)."""
    captured = io.BytesIO()
    out: io.TextIOWrapper
    if closed_stdout:
        read, write = os.pipe()
        os.close(read)
        out = open(write, "w", encoding="utf-8", errors="surrogateescape")  # noqa: SIM115
    else:
        out = io.TextIOWrapper(captured, encoding="utf-8", errors="surrogateescape",
                               write_through=True)
    err = io.StringIO()
    saved_stdin = sys.stdin
    sys.stdin = io.TextIOWrapper(io.BytesIO(stdin), encoding="utf-8")
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main([str(a) for a in argv])
            except SystemExit as exc:           # argparse: --help (0) and usage errors (2)
                assert isinstance(exc.code, int), exc.code
                status = exc.code
    finally:
        sys.stdin = saved_stdin
    if closed_stdout:
        with contextlib.suppress(OSError):     # a write left in its buffer: the pipe is gone
            out.close()
        return status, b"", err.getvalue()
    out.flush()
    return status, captured.getvalue(), err.getvalue()


DIAGNOSTIC = re.compile(r"(\S[^:]*:\d+:\d+|spikekal asm): (error|warning): \S.*")


def assert_documented_end(command: str, status: int, err: str, statuses) -> None:
    """No traceback, no internal error; a status the command documents; a usage error is
    one line ``spikekal CMD: error: ...``; assembler errors are ``file:line:col:``."""
    assert "Traceback" not in err and "internal error" not in err, err
    assert status in statuses, (status, err)
    lines = err.splitlines()
    if status == 2:
        assert len(lines) == 1 and re.match(rf"spikekal( {command})?: error: \S", lines[0]), err
    if command == "asm" and status in (0, 1):
        assert all(DIAGNOSTIC.fullmatch(line) for line in lines), err
