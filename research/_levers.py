"""What the lever studies of the policy share: the interval over training seeds, and what a policy's letters error is
measured against, the oracle's floor and the surrogate MPC per speed.

The floor and the surrogate MPC are read from the stored `figures/oracle.json` and `figures/surrogate_mpc.json`
(`tdcr-lite oracle`): the studies print a policy's errors on the letters as multiples of both.
"""
from __future__ import annotations

import json

import numpy as np

from tdcr_lite import trajectories
from tdcr_lite.paper import config


def references_mm() -> dict:
    """{"floor" | "surrogate MPC": [position error mm at each of trajectories.SPEEDS_MM_S]} on Table I's letters."""
    oracle = json.loads(config.path("figures/oracle.json").read_text())["runs"]["chosen"]["summary"]
    mpc = json.loads(config.path("figures/surrogate_mpc.json").read_text())["chosen"]["summary"]
    return {name: [summary[str(v)]["position_mm"] for v in trajectories.SPEEDS_MM_S]
            for name, summary in (("floor", oracle), ("surrogate MPC", mpc))}


def multiples(letters_mm: list) -> str:
    """'x floor a / b / c, x surrogate MPC d / e / f' for a policy's letters errors (mm) at the three speeds."""
    refs = references_mm()
    return ", ".join(f"x {name} " + " / ".join(f"{e / r:.2f}" for e, r in zip(letters_mm, refs[name]))
                     for name in refs)


def interval(values, resamples: int = 10000, seed: int = 0) -> list:
    """95 % percentile bootstrap interval of the mean over seeds."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), (resamples, len(values)))].mean(1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]
