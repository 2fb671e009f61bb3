"""The layout every tool reads: with only sw, hw and firmware on its search path, an
editor's static analysis (jedi, as in go-to-definition) finds the package's modules,
the gateware's and the firmware's included, without an installed copy."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ("from spikekal.hw.nfu.unit import NFU\n"
          "from spikekal.engines.iss.run import run\n"
          "import spikekal.firmware\n")


def _definitions(sys_path: list[Path]) -> list[tuple[Path, str]]:
    """Where jedi's go-to-definition takes each name of SOURCE, from a test file."""
    jedi = pytest.importorskip("jedi", reason="jedi is in the check extra (.ci/run installs it)")
    project = jedi.Project(ROOT, sys_path=[str(p) for p in sys_path], smart_sys_path=False)
    script = jedi.Script(SOURCE, path=ROOT / "tests" / "hw" / "nfu" / "test_directed.py",
                         project=project)
    found = []
    for line, column in ((1, 33), (2, 29), (3, 18)):
        found += [(n.module_path, n.name) for n in script.goto(line, column, follow_imports=True)]
    return found


def test_jedi_resolves_the_package_from_its_three_folders():
    assert _definitions([ROOT / "sw", ROOT / "hw", ROOT / "firmware"]) == [
        (ROOT / "hw" / "spikekal" / "hw" / "nfu" / "unit.py", "NFU"),
        (ROOT / "sw" / "spikekal" / "engines" / "iss" / "run.py", "run"),
        (ROOT / "firmware" / "spikekal" / "firmware" / "__init__.py", "firmware"),
    ]


def test_jedi_finds_nothing_without_them():
    assert _definitions([]) == []
