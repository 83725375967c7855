"""What a policy's letters error is measured against: the oracle's floor and the surrogate MPC, per speed.

Read from the stored `figures/oracle.json` and `figures/surrogate_mpc.json` (`tdcr-lite oracle`): the lever studies
print a policy's errors on the letters as multiples of both.
"""
from __future__ import annotations

import json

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
