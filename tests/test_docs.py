"""The project's own docs: plain text that renders (no control characters from a mangled escape)."""

from pathlib import Path

import pytest

DOCS = sorted((Path(__file__).resolve().parents[1] / "docs").glob("*.md"))


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_docs_have_no_control_characters(path):
    text = path.read_text(encoding="utf-8")
    bad = sorted({repr(c) for c in text if ord(c) < 32 and c != "\n"})
    assert not bad, f"{path.name}: control characters {bad} (a LaTeX backslash lost in a string escape?)"


def test_the_docs_are_there():
    assert {"README.md", "models.md", "controllers.md", "scenarios.md", "findings.md"} <= {p.name for p in DOCS}
