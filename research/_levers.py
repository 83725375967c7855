"""What the research scripts share: their printouts kept in files, the interval over training seeds, and what a
policy's letters error is measured against, the oracle's floor and the surrogate MPC per speed.

Each script run from the command line keeps what it printed in `research/printouts/` (`run_recorded`), so that the
findings that quote it can be checked against it (tests/test_doc_numbers.py). The floor and the surrogate MPC are
read from the stored `figures/oracle.json` and `figures/surrogate_mpc.json` (`tdcr-lite oracle`): the studies print
a policy's errors on the letters as multiples of both.
"""
from __future__ import annotations

import io
import json
import re
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np

from tdcr_lite import trajectories
from tdcr_lite.atomic import atomic_write
from tdcr_lite.paper import artefacts

from studies import statistics

PRINTOUTS = Path(__file__).resolve().parent / "printouts"


def printout_path(script: str, argv: list) -> Path:
    """research/printouts/<script>[_<argument>...].txt: one file per command line (options without their dashes,
    any character other than letters, digits, '.' and '-' as '_')."""
    words = [script, *(str(a).lstrip("-") for a in argv)]
    return PRINTOUTS / (re.sub(r"[^\w.-]", "_", "_".join(words)) + ".txt")


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self):
        for stream in self.streams:
            stream.flush()


def run_recorded(main, script_file: str, argv=None) -> Path:
    """Run main(argv) (default: the command line's arguments) printing as usual, and keep what it printed in
    `printout_path`: the command on the first line, then every printed line. Written atomically once main returns,
    so a failed or interrupted run leaves the last complete printout."""
    argv = sys.argv[1:] if argv is None else list(argv)
    kept = io.StringIO()
    with redirect_stdout(_Tee(sys.stdout, kept)):
        main(argv)
    script = Path(script_file).stem
    path = printout_path(script, argv)
    path.parent.mkdir(exist_ok=True)
    with atomic_write(path, "w") as f:
        f.write(f"$ python research/{script}.py {' '.join(argv)}".rstrip() + "\n" + kept.getvalue())
    return path


def references_mm() -> dict:
    """{"floor" | "surrogate MPC": [position error mm at each of trajectories.SPEEDS_MM_S]} on Table I's letters."""
    oracle = json.loads(artefacts.path("figures/oracle.json").read_text())["runs"]["chosen"]["summary"]
    mpc = json.loads(artefacts.path("figures/surrogate_mpc.json").read_text())["chosen"]["summary"]
    return {name: [summary[str(v)]["position_mm"] for v in trajectories.SPEEDS_MM_S]
            for name, summary in (("floor", oracle), ("surrogate MPC", mpc))}


def multiples(letters_mm: list) -> str:
    """'x floor a / b / c, x surrogate MPC d / e / f' for a policy's letters errors (mm) at the three speeds."""
    refs = references_mm()
    return ", ".join(f"x {name} " + " / ".join(f"{e / r:.2f}" for e, r in zip(letters_mm, refs[name]))
                     for name in refs)


def interval(values, resamples: int = statistics.RESAMPLES, seed: int = 0) -> list:
    """95 % percentile bootstrap interval of the mean over seeds (`studies.statistics`)."""
    return statistics.mean_interval(values, statistics.resamples(np.random.default_rng(seed), len(values), resamples))
