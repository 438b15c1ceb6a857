"""Code, docstrings, comments, tests, recipes and notes cite equations, files and docs/, never an
issue-tracker number nor a document outside the repository (those are not there, and move)."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FOLDERS = ("hydrolog", "tests", "benchmarks", "recipes", "docs", "sample_logs", ".ci")
FILES = ("README.md", "setup.py", "pyproject.toml")
SUFFIXES = {".py", ".toml", ".md", ".sh", ".txt", ".cfg", ".dbc", ""}

#: "issue 5", "Issues #12", "(#7)", " #12:" -- but not CSS colours (#345;) nor candump frames (100#0102)
CITATION = re.compile(r"\b[Ii]ssues?\s*#?\s*\d+|(?<![\w#&])#\d+(?=[\s),.:]|$)", re.M)


def _texts():
    paths = [REPO / f for f in FILES]
    for folder in FOLDERS:
        paths += [p for p in (REPO / folder).rglob("*") if p.is_file() and p.suffix in SUFFIXES
                  and "__pycache__" not in p.parts]
    for p in paths:
        if p.is_file() and p != Path(__file__).resolve():   # this file shows the forms it forbids
            yield p, p.read_text(errors="replace")


def test_no_file_cites_an_issue_number():
    hits = [f"{p.relative_to(REPO)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}"
            for p, text in _texts() for m in CITATION.finditer(text)]
    assert not hits, "cite equations, files or docs/ instead:\n" + "\n".join(hits)


def test_no_file_cites_the_design_notes_outside_the_repository():
    # the original contract moved into docs/design.md
    hits = [f"{p.relative_to(REPO)}" for p, text in _texts() if "DESIGN.md" in text or "shared/seed" in text]
    assert not hits, ("cite docs/design.md (or the paper by name, docs/README.md) instead of files outside "
                      "the repository in: " + ", ".join(hits))


def test_the_pattern_catches_citations_and_spares_colours_and_can_frames():
    for bad in ("see issue 5", "Issue #12:", "(issues 3)", "fixed in #7.", "(#14)"):
        assert CITATION.search(bad), bad
    for fine in ("color: #345;", "can0 100#0102", "eq. 31", "&#39;", "issues: []"):
        assert not CITATION.search(fine), fine
