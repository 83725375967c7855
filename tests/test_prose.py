"""The reviewer's prose stays readable: README's Results, docs/results.md and docs/findings.md average at most 25
words a sentence, none over 45 (tables, code and headings aside; a bullet counts as a sentence)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MEAN_WORDS, MAX_WORDS = 25, 45


def prose_text(path: Path, section: str | None = None) -> str:
    """A markdown file's running text (of one '## ' section, if given): no tables, code blocks, headings or
    comments; links as their text, inline code as one word; lines joined."""
    text = path.read_text()
    if section:
        start = text.index(f"## {section}")
        end = text.find("\n## ", start + 1)
        text = text[start:end if end > 0 else len(text)]
    keep, code = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            code = not code
            continue
        if code or line.startswith(("|", "#", "<!--", "![")):
            continue
        keep.append(line)
    text = " ".join(" ".join(keep).split())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"`[^`]*`", "X", text)


def sentences(text: str) -> list:
    """Word lists of the sentences of text: split after . ! ? before a capital, and at each bullet."""
    out = []
    for part in re.split(r"(?<=[.!?])\s+(?=[A-Z*(])|\s- ", text):
        words = [w for w in part.split() if re.search(r"\w", w)]
        if len(words) >= 3:
            out.append(words)
    return out


def test_the_sentence_splitter_counts_what_it_should():
    words = [len(s) for s in sentences(prose_text_of("One two three. Four five six seven.\n- a bullet of five words"))]
    assert words == [3, 4, 5]


def prose_text_of(markdown: str) -> str:
    return " ".join(markdown.split())


@pytest.mark.parametrize("doc, section", [("README.md", "Results"), ("docs/results.md", None), ("docs/findings.md", None)])
def test_reviewer_prose_keeps_its_sentences_short(doc, section):
    lengths = [len(s) for s in sentences(prose_text(ROOT / doc, section))]
    long = [" ".join(s) for s in sentences(prose_text(ROOT / doc, section)) if len(s) > MAX_WORDS]
    assert sum(lengths) / len(lengths) <= MEAN_WORDS, f"{doc}: {sum(lengths) / len(lengths):.1f} words a sentence"
    assert long == [], f"{doc}: sentences over {MAX_WORDS} words: {long[:2]}"
