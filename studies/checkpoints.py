"""Where the studies' policy checkpoints live: their own tracked folder, beside the package's.

A study's policy is named by content (`tdcr_lite.paper.registry`). One the package ships (a Table I row, an
ablation or a sweep point) is that file; every other one the studies train is `CHECKPOINTS/policy_<key>.pt`.
`data_sample/` so holds only what the course and the main job load.
"""
from __future__ import annotations

from tdcr_lite.paper import registry

CHECKPOINTS = "studies/checkpoints"  # the seed study's tracked policies (relative to the repository)
TRACKED_LIMIT_MB = 15.0  # CHECKPOINTS' tracked files at most, MB (10^6 bytes): `seeds.Arm.shipped` is chosen to fit


def entry(pcfg, tcfg, surrogate: str = "gru", directory=None) -> tuple:
    """`registry.entry` with the studies' folder tracked: a shipped or tracked policy is that file, any other one
    trains into `directory` (default CHECKPOINTS)."""
    return registry.entry(pcfg, tcfg, surrogate, directory or CHECKPOINTS, tracked=(CHECKPOINTS,))
