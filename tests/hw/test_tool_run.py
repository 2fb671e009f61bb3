"""A tool started by ``run_tool`` ends when the process that started it is killed; a
plain child (the control) outlives it, as place and route's nextpnr did."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the parent-death signal is Linux's")

# The parent starts the tool from a worker thread (as a Dask worker does), the tool
# writes its pid and sleeps; the parent then waits to be killed.
PARENT = textwrap.dedent("""
    import subprocess, sys, threading, time
    from spikekal.hw.tool_run import run_tool
    run = run_tool if sys.argv[1] == "tied" else subprocess.run
    tool = [sys.executable, "-c",
            "import os, time; open(%r, 'w').write(str(os.getpid())); time.sleep(120)"
            % sys.argv[2]]
    threading.Thread(target=run, args=(tool,), daemon=True).start()
    time.sleep(120)
""")


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _tool_after_parent_killed(mode: str, tmp_path, wait: float) -> tuple[int, bool]:
    """Start the parent, kill it, and say whether its tool still runs ``wait`` s later."""
    pid_file = tmp_path / f"{mode}.pid"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, mode, str(pid_file)])
    try:
        for _ in range(200):
            if pid_file.exists() and pid_file.read_text():
                break
            time.sleep(0.05)
        tool = int(pid_file.read_text())
        assert _alive(tool)
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if not _alive(tool):
            return tool, False
        time.sleep(0.05)
    return tool, _alive(tool)


def test_tied_tool_dies_with_its_parent(tmp_path):
    _, alive = _tool_after_parent_killed("tied", tmp_path, wait=5.0)
    assert not alive


def test_plain_child_outlives_its_parent(tmp_path):
    tool, alive = _tool_after_parent_killed("plain", tmp_path, wait=1.0)
    try:
        assert alive
    finally:
        if alive:
            os.kill(tool, signal.SIGKILL)
