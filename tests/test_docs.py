"""The README and docs/ stay true to the repository: their links resolve and their tables are the stored files' drawings
(every number of their text: test_doc_numbers.py)."""
import re
from pathlib import Path

import pytest

from tdcr_lite.paper import doc_tables

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    return {github_anchor(line.lstrip("#")) for line in path.read_text().splitlines() if line.startswith("#")}


def test_anchor_rule():
    assert github_anchor(" Results: the paper against this reproduction") == "results-the-paper-against-this-reproduction"
    assert github_anchor("1. Augmentation against no augmentation") == "1-augmentation-against-no-augmentation"


def test_docs_exist():
    names = {p.name for p in DOCS}
    assert {"README.md", "findings.md", "tuning.md"} <= names


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_relative_links_resolve(doc):
    """Every relative link (files, figures, #anchors) in README.md and docs/*.md points at something that exists."""
    broken = []
    for target in LINK.findall(doc.read_text()):
        if re.match(r"[a-z]+://", target):
            continue  # no network at test time; external links are not checked
        file_part, _, anchor = target.partition("#")
        path = (doc.parent / file_part).resolve() if file_part else doc
        if not path.exists():
            broken.append(f"{target}: no file {path.relative_to(ROOT) if ROOT in path.parents else path}")
        elif anchor and anchor not in anchors(path):
            broken.append(f"{target}: no heading #{anchor} in {path.name}")
    assert not broken, f"{doc.name}: " + "; ".join(broken)


# ------------------------------------------------------------------ the drawn tables
def test_every_marked_table_is_drawn_from_the_stored_files():
    """README's Table I and docs/results.md's tables of measured numbers are `doc_tables`' drawings of figures/:
    a table edited by hand, or one a retrain left behind, fails (`tdcr-lite docs` redraws them)."""
    assert doc_tables.stale() == [], "run `tdcr-lite docs` to redraw these from figures/"
    marked = {m.group(1) for doc in doc_tables.DOCS for m in map(doc_tables.MARKER.match,
                                                                   (ROOT / doc).read_text().splitlines()) if m}
    assert marked == set(doc_tables.TABLES), f"tables drawn but shown nowhere: {set(doc_tables.TABLES) - marked}"


def test_a_stale_table_is_redrawn_and_an_unknown_one_refused():
    drawn = doc_tables.table1()
    stale_row = drawn[2].replace(drawn[2].split(" | ")[1], "99.99 / 9.9")
    text = "before\n<!-- table: table1 -->\n" + "\n".join(drawn[:2] + [stale_row] + drawn[3:]) + "\nafter\n"
    assert doc_tables.redraw(text) == "before\n<!-- table: table1 -->\n" + "\n".join(drawn) + "\nafter\n"
    with pytest.raises(ValueError, match=r"x.md line 2: unknown table 'table9'"):
        doc_tables.redraw("a\n<!-- table: table9 -->\n| x |\n", where="x.md")


