"""docs/isa.md must carry exactly the tables the ISA table generates."""

import pytest

from spikekal.generators import isa_docs
from spikekal.isa.table import INSTRUCTIONS
from tests.support.paths import DOCS

DOC = DOCS / "isa.md"


def test_docs_isa_md_is_up_to_date():
    text = DOC.read_text()
    assert isa_docs.render(text) == text, \
        "docs/isa.md is stale: run python -m spikekal.generators.isa_docs"


def test_every_instruction_appears_once_in_the_tables():
    rendered = "".join(isa_docs.sections().values())
    for row in INSTRUCTIONS:
        assert rendered.count(f"| `{row.name}` |") == 1, row.name


def test_render_replaces_stale_section_and_rejects_missing():
    text = DOC.read_text()
    stale = text.replace("| `nfu.tick` |", "| `nfu.tock` |", 1)
    assert stale != text and isa_docs.render(stale) == text
    with pytest.raises(ValueError, match="nfu-registers"):
        isa_docs.render(text.replace("GENERATED: nfu-registers", "GENERATED: gone"))


def test_main_writes_file(tmp_path, capsys):
    path = tmp_path / "isa.md"
    path.write_text(DOC.read_text().replace("| `add` |", "| `dda` |", 1))
    assert isa_docs.main([str(path)]) == 0
    assert path.read_text() == DOC.read_text()
    assert isa_docs.main([str(path)]) == 0
    assert "up to date" in capsys.readouterr().out
