"""The README's notebook session runs as written, and every name it uses is the API's."""
import re

import pytest

from spikekal import api
from tests.support.paths import ROOT


def _snippet() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## From Python"):text.index("## Layout")]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match is not None, "the README's From Python section has a python block"
    return match.group(1)


@pytest.mark.slow
def test_the_readme_snippet_runs(capsys):
    exec(compile(_snippet(), "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("True ")                 # the machine equals the golden model
    assert lines[2] == "True"                           # the same words on the ISS


def test_the_readme_names_only_exported_api_functions():
    text = (ROOT / "README.md").read_text()
    used = set(re.findall(r"\bapi\.(\w+)\(", text))
    assert used and used <= set(api.EXPORTS)
