"""The student's copy of a notebook: every cell that would reveal an answer keeps its code and loses its output.

An answer cell is a code cell that runs a checker (`exercises.check_...`), prints the package's implementation
(`exercises.show_implementation`) or carries the cell tag `answer` (a predict-then-run result). A notebook
executed with the reference solutions (TDCR_SOLUTIONS=1) stores "correct" and the package's code in those cells;
`strip` removes them, so the committed notebook shows the student nothing before they try.

    python -m tdcr_lite.course.student_copy notebooks/*.ipynb     # strip in place; prints what changed

nbgrader's `generate_assignment` and otter-grader's `assign` make a separate student notebook from an
instructor's copy, with their own metadata and tooling. Here one notebook is both: the reference solutions live
in notebooks/solutions/*.py, the checkers grade in place, and the test suite runs the same committed file with
the solutions injected. Stripping a few outputs needs no extra dependency.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..atomic import atomic_write

MARKERS = ("exercises.check_", "exercises.show_implementation(")  # code that grades or reveals an answer
TAG = "answer"  # a cell tag for any other cell whose output is an answer


def is_answer(cell: dict) -> bool:
    """Whether a cell's output would reveal an answer."""
    if cell.get("cell_type") != "code":
        return False
    source = "".join(cell.get("source", ""))
    return any(m in source for m in MARKERS) or TAG in cell.get("metadata", {}).get("tags", [])


def strip(notebook: dict) -> list[int]:
    """Clear the outputs and execution counts of the answer cells of a notebook (in place); their indices."""
    changed = []
    for k, cell in enumerate(notebook["cells"]):
        if is_answer(cell) and (cell.get("outputs") or cell.get("execution_count") is not None):
            cell["outputs"], cell["execution_count"] = [], None
            changed.append(k)
    return changed


def strip_file(path) -> list[int]:
    """strip() a notebook file, rewritten atomically in the layout Jupyter writes (one-space indent)."""
    path = Path(path)
    try:
        notebook = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable notebook ({exc})") from None
    changed = strip(notebook)
    widgets = notebook.get("metadata", {}).pop("widgets", None) is not None  # widget state: tens of kB, no answer
    if changed or widgets:
        with atomic_write(path, "w") as f:
            f.write(json.dumps(notebook, indent=1, ensure_ascii=False) + "\n")
    return changed


def main(argv=None) -> int:
    paths = sys.argv[1:] if argv is None else argv
    if not paths:
        print("usage: python -m tdcr_lite.course.student_copy NOTEBOOK.ipynb ...", file=sys.stderr)
        return 2
    for path in paths:
        changed = strip_file(path)
        print(f"{path}: cleared {len(changed)} answer cell{'s' if len(changed) != 1 else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
