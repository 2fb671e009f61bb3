"""External tools a test needs: found on PATH, or the test skips saying which is missing."""
import shutil

import pytest


def require_tool(name: str) -> str:
    """Path of an external tool, or skip the test saying which tool is missing."""
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not installed (.ci/run installs it)")
    return path
