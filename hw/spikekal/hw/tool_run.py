"""Run an external tool (Yosys, nextpnr) as a child that ends with the one who started it.

A place and route runs for minutes. When whoever asked for it is stopped (an
exploration interrupted, a Dask worker killed or lost, a test run cut short), the
tool must stop too, not keep a core busy for the rest of its run on a shared machine.
On Linux each tool is started with the parent-death signal set (``prctl`` with
``PR_SET_PDEATHSIG``): the kernel sends it SIGKILL when the thread that started it
ends, however it ends. Elsewhere the tool is a plain child.

The signal is set in the child between fork and exec (``preexec_fn``). The function
that runs there is looked up in the parent, so the child only calls it.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
from collections.abc import Callable

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _tie_to_parent() -> Callable[[], None] | None:
    """The function that makes a forked child die with its parent, or None where the
    platform has none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def tie() -> None:
        prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        if os.getppid() != parent:  # the parent ended before the signal was set
            os._exit(1)

    return tie


def run_tool(argv: list[str], **options) -> subprocess.CompletedProcess:
    """``subprocess.run(argv, **options)``, the child tied to this thread's life."""
    return subprocess.run(argv, preexec_fn=_tie_to_parent(), **options)
