"""The notebooks as a course: nbval must fail when a checked output no longer matches; every notebook has its frame
and its exercises; a first run with the exercises unfilled raises nowhere."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _checked_cells(nb):
    return [c for c in nb["cells"] if c["cell_type"] == "code" and "NBVAL_CHECK_OUTPUT" in "".join(c["source"])]


def test_every_notebook_has_checked_cells_and_no_widget_state():
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks, "no notebooks found"
    for path in notebooks:
        nb = json.loads(path.read_text())
        checked = _checked_cells(nb)
        assert len(checked) >= 3, f"{path.name}: fewer than 3 checked cells"
        assert all(c.get("execution_count") and c.get("outputs") for c in checked), f"{path.name}: a checked cell has no stored output"
        assert "widgets" not in nb.get("metadata", {}), f"{path.name}: strip widget state"


def test_nbval_fails_when_a_checked_output_changes(tmp_path):
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "data_sample").symlink_to(ROOT / "data_sample")
    nb = json.loads((ROOT / "notebooks" / "00_meet_the_robot.ipynb").read_text())
    cell = _checked_cells(nb)[0]
    out = next(o for o in cell["outputs"] if o.get("name") == "stdout")
    out["text"] = "".join(out["text"]).replace("(9, 6)", "(9, 7)")
    target = tmp_path / "notebooks" / "tampered.ipynb"
    target.write_text(json.dumps(nb))
    env = dict(os.environ, TDCR_FAST="1")
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "--nbval-current-env", "-p", "no:cacheprovider",
         "-x", str(target)], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=600,
    )
    assert result.returncode == 1, result.stdout[-2000:]
    assert "(9, 7)" in result.stdout and "(9, 6)" in result.stdout


def test_every_notebook_states_objectives_prerequisites_time_and_a_summary():
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        frame = "".join(cells[1]["source"]) if cells[1]["cell_type"] == "markdown" else ""
        for part in ("**Objectives.**", "**Prerequisites.**", "**Time.**"):
            assert part in frame, f"{path.name}: the second cell lacks {part}"
        assert any(c["cell_type"] == "markdown" and "".join(c["source"]).startswith("## Summary")
                   for c in cells[-2:]), f"{path.name}: no '## Summary' cell at the end"


FIND_THE_BUG = "# Find the bug: this implementation has exactly one bug."  # a stub's first body line


def _stub(source: str, name: str) -> str | None:
    """How the exercise `name` starts in a notebook's code: "plain" (its body raises NotImplementedError),
    "find the bug" (a plausible implementation with one planted bug, marked by FIND_THE_BUG as its first body
    line), or None."""
    if re.search(rf"^def {name}\(.*\n\s+{re.escape(FIND_THE_BUG)}\n", source, re.M):
        return "find the bug"
    if re.search(rf"^def {name}\(.*\n(.*\n)*?\s+raise NotImplementedError", source, re.M):
        return "plain"
    return None


def _measured(cells: list, name: str) -> bool:
    """Whether the code cell after the exercise's check is an answer cell that measures the student's function
    (a predict-then-verify exercise)."""
    check = next(k for k, c in enumerate(cells) if f"exercises.check_{name}({name})" in "".join(c["source"]))
    after = next((c for c in cells[check + 1:] if c["cell_type"] == "code"), None)
    return (after is not None and "answer" in after.get("metadata", {}).get("tags", [])
            and f"{name}(" in "".join(after["source"]))


def test_every_method_notebook_has_two_exercises_each_with_its_checker_and_solution():
    from tdcr_lite.course import exercises

    thinking = []  # the exercises that are not a plain stub: find the bug, or predict and then measure
    for path in sorted((ROOT / "notebooks").glob("0[0-4]_*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        source = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        names = re.findall(r"^(\w+) = exercises\.solution_or\((\w+)\)", source, re.M)
        assert len(names) >= 2, f"{path.name}: {len(names)} exercise(s), expected at least 2"
        objectives = "".join(cells[1]["source"]).split("**Prerequisites.**")[0]
        assert objectives.count("exercise") >= len(names), f"{path.name}: an exercise missing from the objectives"
        for assigned, name in names:
            assert assigned == name
            form = _stub(source, name)
            assert form is not None, f"{path.name}: {name} is no stub (raise NotImplementedError, or the find-the-bug marker)"
            assert (ROOT / "notebooks" / "solutions" / f"{name}.py").is_file(), f"no reference solution for {name}"
            assert f"exercises.check_{name}({name})" in source, f"{path.name}: {name} is never checked"
            assert callable(getattr(exercises, f"check_{name}"))
            if form == "find the bug" or _measured(cells, name):
                thinking.append(name)
    assert len(thinking) >= 4, f"only {thinking} ask for more than a transcription"


UNFILLED_RUN = """
import contextlib, io, json, sys
import nbformat
from IPython.core.interactiveshell import InteractiveShell
nb = nbformat.read(sys.argv[1], as_version=4)
shell, out = InteractiveShell.instance(), io.StringIO()
for i, cell in enumerate(nb.cells):
    if cell.cell_type == "code":
        source = "\\n".join(l for l in cell.source.splitlines() if not l.startswith("%matplotlib"))
        with contextlib.redirect_stdout(out):
            result = shell.run_cell(source)
        if not result.success:
            sys.exit(f"cell {i}: {result.error_before_exec or result.error_in_exec!r}")
print(json.dumps(out.getvalue()))
"""


@pytest.mark.parametrize("name", [p.name for p in sorted((ROOT / "notebooks").glob("0[0-4]_*.ipynb"))])
def test_a_first_run_with_every_exercise_left_unfilled_raises_nowhere(name):
    """As a student meets a notebook (TDCR_SOLUTIONS unset; the tiny configuration to keep it short): every cell
    runs, each exercise's check says it is not implemented yet, and what builds on an exercise waits for it. The
    cells run in an IPython shell in a fresh interpreter, without a kernel: nbclient's wait for the reply to a cell
    that shows a widget sometimes lasts its whole timeout, and nbval runs the notebooks through a kernel anyway."""
    env = dict(os.environ, TDCR_SOLUTIONS="0", TDCR_FAST="1", MPLBACKEND="Agg")
    run = subprocess.run([sys.executable, "-c", UNFILLED_RUN, name], cwd=ROOT / "notebooks", env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, (run.stderr or run.stdout)[-3000:]  # a failing cell stops the run, named
    text = json.loads(run.stdout.strip().splitlines()[-1])
    cells = json.loads((ROOT / "notebooks" / name).read_text())["cells"]
    source = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    forms = {n: _stub(source, n) for n in re.findall(r"^(\w+) = exercises\.solution_or\(", source, re.M)}
    assert len(forms) >= 2
    assert text.count("not implemented yet") == sum(f == "plain" for f in forms.values())
    for exercise, form in forms.items():  # a find-the-bug stub runs: its check names what is wrong
        assert f"{exercise}: not {'implemented yet' if form == 'plain' else 'yet'}" in text, exercise
    assert ": correct" not in text
