"""The committed notebooks are the student's copy: no stored verdict, no printout of the package's implementation
(tdcr_lite.course.student_copy), while the suite's run with the solutions still fails on a wrong answer."""
import json
import re
from pathlib import Path

import pytest

from tdcr_lite.course import exercises, student_copy

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _output_text(cell: dict) -> str:
    parts = []
    for o in cell.get("outputs", []):
        parts.append("".join(o.get("text", "")))
        for kind in ("text/plain", "text/markdown", "text/html"):
            parts.append("".join(o.get("data", {}).get(kind, "")))
    return "\n".join(parts)


def _solution_lines() -> set:
    """The reference solutions' code lines long enough to be an answer (not a signature or a return of a name)."""
    lines = set()
    for path in (ROOT / "notebooks" / "solutions").glob("*.py"):
        for line in path.read_text().splitlines():
            code = line.strip()
            if len(code) >= 25 and not code.startswith(("#", '"""', "def ", "from ", "import ")):
                lines.add(code)
    return lines


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_a_committed_notebook_reveals_no_answer(path):
    cells = json.loads(path.read_text())["cells"]
    shown = [k for k, c in enumerate(cells) if student_copy.is_answer(c) and (c.get("outputs") or c.get("execution_count"))]
    assert shown == [], f"{path.name}: answer cells with stored output {shown} (python -m tdcr_lite.course.student_copy)"
    outputs = "\n".join(_output_text(c) for c in cells)
    verdicts = re.findall(r"^\w+: correct", outputs, re.M)
    assert verdicts == [], f"{path.name}: stored verdicts {verdicts}"
    revealed = [line for line in _solution_lines() if line in outputs]
    assert revealed == [], f"{path.name}: stored outputs hold solution lines {revealed[:3]}"


def test_every_exercise_s_check_and_implementation_cell_is_an_answer_cell():
    found = 0
    for path in NOTEBOOKS:
        for c in json.loads(path.read_text())["cells"]:
            source = "".join(c["source"]) if c["cell_type"] == "code" else ""
            if "exercises.check_" in source or "inspect.getsource(" in source and "exercises" in source:
                assert student_copy.is_answer(c)
                found += "exercises.check_" in source
    assert found >= 13  # every exercise of notebooks 00-04 has its check


def _cell(source: str, outputs=("x",), tags=()) -> dict:
    return {"cell_type": "code", "source": source, "execution_count": 3, "metadata": {"tags": list(tags)},
            "outputs": [{"output_type": "stream", "name": "stdout", "text": o} for o in outputs]}


def test_strip_clears_exactly_the_answer_cells():
    nb = {"cells": [_cell("exercises.check_x(x)", ["x: correct"]), _cell("print(1)", ["1"]),
                    _cell("exercises.show_implementation(ok, f)", ["def f(): ..."]), _cell("run()", ["12.3"], ["answer"]),
                    {"cell_type": "markdown", "source": "exercises.check_ in prose", "metadata": {}}]}
    assert student_copy.strip(nb) == [0, 2, 3]
    assert [c.get("outputs") for c in nb["cells"][:4]] == [[], [{"output_type": "stream", "name": "stdout",
                                                                  "text": "1"}], [], []]
    assert nb["cells"][1]["execution_count"] == 3 and nb["cells"][0]["execution_count"] is None
    assert student_copy.strip(nb) == []  # already the student's copy


def test_strip_file_names_an_unreadable_notebook(tmp_path):
    bad = tmp_path / "bad.ipynb"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.ipynb: not a readable notebook"):
        student_copy.strip_file(bad)


def test_a_failing_check_raises_with_the_solutions_and_prints_without(monkeypatch, capsys):
    def wrong(action):
        return action * 0

    monkeypatch.setenv(exercises.SOLUTIONS_ENV, "0")
    assert exercises.check_action_constraint(wrong) is False
    assert "not yet" in capsys.readouterr().out
    assert exercises.confirm("a comparison", False) is False
    monkeypatch.setenv(exercises.SOLUTIONS_ENV, "1")
    with pytest.raises(AssertionError, match="check_action_constraint: the reference solution"):
        exercises.check_action_constraint(wrong)
    with pytest.raises(AssertionError, match="a comparison: False"):
        exercises.confirm("a comparison", False)
    assert exercises.confirm("a comparison", True) is True


def test_the_implementation_shows_only_once_the_check_passed(capsys):
    from tdcr_lite.actions import constrain_action

    exercises.show_implementation(False, constrain_action)
    assert capsys.readouterr().out.startswith("The package's constrain_action appears here once your check")
    exercises.show_implementation(True, constrain_action, start="def constrain_action", end='"""')
    assert capsys.readouterr().out.startswith("def constrain_action(")


FIND_THE_BUG = "# Find the bug: this implementation has exactly one bug."  # the first body line of such a stub


def test_every_exercise_has_graded_hints_between_its_stub_and_its_check():
    """Two or three collapsible hints after each exercise's stub (a plain one, or one with a bug to find): a nudge,
    the structure, the key line."""
    exercises_seen = 0
    for path in NOTEBOOKS:
        cells = json.loads(path.read_text())["cells"]
        for k, c in enumerate(cells):
            source = "".join(c["source"]) if c["cell_type"] == "code" else ""
            stub = re.search(r"^def (\w+)\(", source, re.M)
            if not (stub and ("raise NotImplementedError" in source or FIND_THE_BUG in source)):
                continue
            check = next(j for j in range(k + 1, len(cells)) if f"exercises.check_{stub.group(1)}" in "".join(cells[j]["source"]))
            between = " ".join("".join(cells[j]["source"]) for j in range(k + 1, check) if cells[j]["cell_type"] == "markdown")
            hints = re.findall(r"<summary>Hint \d: [^<]+</summary>", between)
            assert 2 <= len(hints) <= 3, f"{path.name}: {stub.group(1)} has {len(hints)} hints before its check"
            exercises_seen += 1
    assert exercises_seen >= 13  # the plain stubs and the find-the-bug ones
