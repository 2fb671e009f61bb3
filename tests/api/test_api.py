"""The public API: every name ``spikekal.api`` exports resolves, and the names type checkers
see are the same ones."""
import ast
import importlib
from pathlib import Path

import spikekal.api

SOURCE = Path(spikekal.api.__file__)


def _type_checking_names() -> dict[str, str]:
    tree = ast.parse(SOURCE.read_text())
    block = next(node for node in tree.body if isinstance(node, ast.If)
                 and getattr(node.test, "id", None) == "TYPE_CHECKING")
    return {alias.asname or alias.name: str(node.module) for node in block.body
            if isinstance(node, ast.ImportFrom) for alias in node.names}


def test_type_checkers_see_the_exported_names():
    assert _type_checking_names() == spikekal.api.EXPORTS


def test_every_exported_name_resolves_to_its_module():
    for name, module in spikekal.api.EXPORTS.items():
        value = getattr(spikekal.api, name)
        assert value is getattr(importlib.import_module(module), name), name
