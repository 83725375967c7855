"""The course's stated times are the estimate of tdcr_lite.course.timing, and the core path fits an afternoon."""
import json
from pathlib import Path

import pytest

from tdcr_lite.course import timing

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("0*.ipynb"))
CORE_PATH_LIMIT_MIN = 240  # the course's promise: the core path in one afternoon


def _md(text):
    return {"cell_type": "markdown", "metadata": {}, "source": text}


def _code(text, outputs=()):
    return {"cell_type": "code", "metadata": {}, "source": text, "execution_count": 1, "outputs": list(outputs)}


def test_the_estimate_counts_reading_output_figures_think_and_exercises(tmp_path):
    (tmp_path / "solutions").mkdir()
    (tmp_path / "solutions" / "step.py").write_text('def step(x):\n    """Doc."""\n    # a comment\n    y = x + 1\n'
                                                     '    return y\n')
    words = " ".join(["word"] * 300)
    nb = {"cells": [_md("# title"), _md(words + " <details>" + words + "</details>"),
                    _code("exercises.check_step(step)", [{"output_type": "stream", "text": " ".join(["n"] * 600)}]),
                    _md("**Think.** why?"),
                    _md("## 9. More (optional)\n" + words),
                    _code("plot()", [{"output_type": "display_data", "data": {"image/png": "x", "text/plain": "F"}}])]}
    path = tmp_path / "n.ipynb"
    path.write_text(json.dumps(nb))
    e = timing.estimate(path)
    assert timing.solution_lines(tmp_path / "solutions" / "step.py") == 2
    reading = (1 + 300 + 2) / timing.READING_WPM  # "title", the words outside <details>, "Think why"
    core = (reading + 600 / timing.OUTPUT_WPM + timing.EXERCISE_BASE_MIN + 2 * timing.EXERCISE_LINE_MIN
            + timing.THINK_MIN)
    assert e.core_min == pytest.approx(core)
    assert e.all_min == pytest.approx(core + (3 + 300) / timing.READING_WPM + timing.FIGURE_MIN)  # "9 More optional"
    assert e.exercises == (("step", "core"),)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_each_notebook_states_its_estimated_time(path):
    stated = timing.stated_minutes(path)
    assert stated is not None, f"{path.name}: its frame states no '**Time.** About N min on the core path, M min ...'"
    assert stated == timing.estimate(path).stated(), f"{path.name}: states {stated}, estimated {timing.estimate(path)}"


def test_the_core_path_fits_an_afternoon_and_readme_states_it():
    core = sum(timing.estimate(p).core_min for p in NOTEBOOKS)
    assert core <= CORE_PATH_LIMIT_MIN, f"the core path is {core:.0f} min"
    hours = f"{sum(timing.estimate(p).stated()[0] for p in NOTEBOOKS) / 60:.1f} h"
    assert f"core path about {hours}" in (ROOT / "README.md").read_text()
