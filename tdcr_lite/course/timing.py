"""How long a notebook takes a graduate student, estimated from what it asks them to read and write.

    minutes = reading + output + figures + think prompts + exercises, with

    reading    markdown words / READING_WPM         (dense technical prose with equations), without the
               collapsed <details> blocks: hints and Think answers are opened on demand, and their time is in
               the exercise's and the prompt's
    output     printed words of stored outputs / OUTPUT_WPM   (tables and numbers, skimmed)
    figures    FIGURE_MIN per stored figure
    think      THINK_MIN per "Think" prompt (predict, then open the answer)
    exercises  EXERCISE_BASE_MIN + EXERCISE_LINE_MIN per line of the reference solution, per exercise

A section or subsection whose heading says "(optional)" is outside the core path, up to the next heading of its
level or above. Every notebook's frame states its
core and full estimate (`stated_minutes`), and a test holds them to this estimate, so a change to the course moves
the stated time with it. The answer cells of the committed notebooks store no output, so their printouts are not
counted: a student reads their own.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

READING_WPM = 150  # words per minute
OUTPUT_WPM = 300
FIGURE_MIN = 1.0
THINK_MIN = 3.0
EXERCISE_BASE_MIN = 10.0  # reading the prompt, planning, running the check
EXERCISE_LINE_MIN = 2.0  # per line of the reference solution
ROUND_MIN = 5  # stated times are rounded to this
OPTIONAL = "(optional)"
WORD = re.compile(r"[A-Za-z0-9_]+")
COLLAPSED = re.compile(r"<details>.*?</details>", re.S)


@dataclass(frozen=True)
class Estimate:
    """Minutes for one notebook: the core path and everything (core + optional)."""
    core_min: float
    all_min: float
    markdown_words: int
    exercises: tuple

    def stated(self) -> tuple:
        """(core, all) rounded to ROUND_MIN minutes, as the notebook states them."""
        return tuple(int(ROUND_MIN * round(m / ROUND_MIN)) for m in (self.core_min, self.all_min))


def solution_lines(path) -> int:
    """Code lines of a reference solution: without its signature, docstring, comments, imports and blank lines."""
    lines, in_doc = 0, False
    for raw in Path(path).read_text().splitlines():
        line = raw.strip()
        if line.startswith('"""') or line.endswith('"""'):
            in_doc = not in_doc if line.count('"""') == 1 else in_doc
            continue
        if in_doc or not line or line.startswith(("#", "def ", "import ", "from ", "@")):
            continue
        lines += 1
    return lines


def _output_words(cell: dict) -> tuple:
    words = figures = 0
    for o in cell.get("outputs", []):
        data = o.get("data", {})
        figures += "image/png" in data
        text = "".join(o.get("text", "")) or "".join(data.get("text/markdown", ""))
        words += len(WORD.findall(text))
    return words, figures


def _cell_minutes(cell: dict, solutions: Path) -> tuple:
    """(minutes, markdown words, exercise name or None) of one cell."""
    source = "".join(cell.get("source", ""))
    if cell["cell_type"] == "markdown":
        words = len(WORD.findall(COLLAPSED.sub(" ", source)))
        return words / READING_WPM + THINK_MIN * source.count("**Think"), words, None
    words, figures = _output_words(cell)
    minutes = words / OUTPUT_WPM + FIGURE_MIN * figures
    match = re.search(r"exercises\.check_(\w+)\(", source)
    if match and (solutions / f"{match.group(1)}.py").is_file():
        minutes += EXERCISE_BASE_MIN + EXERCISE_LINE_MIN * solution_lines(solutions / f"{match.group(1)}.py")
        return minutes, 0, match.group(1)
    return minutes, 0, None


def _heading(cell: dict) -> tuple | None:
    """(level, text) of a markdown cell's first heading line ('## 5. Path dependence' -> (2, ...)), or None."""
    if cell["cell_type"] != "markdown":
        return None
    for line in "".join(cell.get("source", "")).splitlines():
        if line.startswith("#"):
            return len(line) - len(line.lstrip("#")), line
    return None


def estimate(path, solutions=None) -> Estimate:
    """The estimate of one notebook file (solutions: the folder of reference solutions, default beside it)."""
    path = Path(path)
    solutions = Path(solutions) if solutions else path.parent / "solutions"
    cells = json.loads(path.read_text())["cells"]
    core = total = 0.0
    words, exercises, optional_level = 0, [], None  # the level of the optional heading we are under, if any
    for cell in cells:
        heading = _heading(cell)
        if heading is not None:
            level, text = heading
            if optional_level is not None and level <= optional_level:
                optional_level = None
            if optional_level is None and OPTIONAL in text:
                optional_level = level
        optional = optional_level is not None
        minutes, w, exercise = _cell_minutes(cell, solutions)
        total += minutes
        words += w
        if not optional:
            core += minutes
        if exercise:
            exercises.append((exercise, "optional" if optional else "core"))
    return Estimate(core, total, words, tuple(exercises))


STATED = re.compile(r"\*\*Time\.\*\* About (\d+) min on the core path, (\d+) min with the optional sections")


def stated_minutes(path) -> tuple | None:
    """(core, all) as a notebook's frame (its second cell) states them, or None."""
    cells = json.loads(Path(path).read_text())["cells"]
    match = STATED.search("".join(cells[1].get("source", ""))) if len(cells) > 1 else None
    return (int(match.group(1)), int(match.group(2))) if match else None
