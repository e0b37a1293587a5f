"""docs/fmus/ is generated from the variable list: regenerating it changes nothing."""
from __future__ import annotations

from pathlib import Path

from cycle_runner.export.interface_docs import pages
from cycle_runner.fmus import KINDS, model_variables

DOCS = Path(__file__).resolve().parent.parent / "docs" / "fmus"


def test_the_pages_are_up_to_date():
    for name, text in pages().items():
        assert (DOCS / name).read_text() == text, \
            f"docs/fmus/{name} is stale: run python -m cycle_runner.export.interface_docs"
    assert sorted(p.name for p in DOCS.glob("*.md")) == sorted(pages())


def test_every_variable_has_its_row_with_unit_and_range():
    for kind in KINDS:
        text = (DOCS / f"{kind}.md").read_text()
        rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines()
                if line.startswith("| `")}
        model = model_variables(kind, 4)
        assert list(rows) == [v.name for v in model.variables]
        for v in model.variables:
            cells = [c.strip() for c in rows[v.name].split("|")[1:-1]]
            assert cells[3:6] == [v.causality, v.variability, v.unit], v.name
    plant = (DOCS / "plant.md").read_text()
    assert "| `stiffness` | Real | n | parameter | fixed | N.m/rad | 300, 420, 300, 300 | all 1e+06 | 300 | [1, 1e+07] |" in plant
    assert "| `tau_max` | Real | n | parameter | fixed | N.m | 6, 8.4, 6, 6 | all 1000 | 1000 | (0, 1e+06] |" in plant
