"""docs/: the index lists every note, and every note it lists exists."""

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_index_lists_every_note_and_only_notes_that_exist():
    index = (DOCS / "README.md").read_text()
    linked = set(re.findall(r"\]\(([\w.-]+\.md)\)", index))
    present = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert "design.md" in linked
    assert linked <= present, f"listed but missing: {sorted(linked - present)}"
    assert present <= linked, f"add a row to docs/README.md for: {sorted(present - linked)}"
