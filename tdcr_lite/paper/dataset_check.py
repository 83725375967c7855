"""The main job's first stage: the shipped dataset regenerates from the collection config stored in it.

What "regenerates" means, measured by regenerating the collection under torch's native kernels and under
`ATEN_CPU_CAPABILITY=default` (`python benchmarks/cross_kernel.py`, which prints each path's check):
  - the session and step indices are equal, and every number agrees to float32 storage rounding
    (DATA_TOLERANCE), except after an encoder flip;
  - an encoder flip: a motor length that lies on an encoder count boundary (`RobotParams.encoder_resolution_mm`)
    is rounded to the neighbouring count when its last float64 bit differs, which the CPU's kernels decide. That
    row's motor readings then differ by whole counts (0.005 mm, and 0.25 mm/s in the velocity read from them),
    the collecting controller's actions follow them (measured up to 1.8e-3 mm/s) and so, slightly, does the
    robot (9.2e-5 mm on the noise-free tip). Measured: no flip under the native kernels, 55 of 60 000 rows
    (0.09 %, in 5 of 40 sessions) under the portable ones. A regeneration matches with the numbers of a session
    that has a flip within FLIP_TOLERANCE, and flips in at most MAX_FLIP_FRACTION of the rows.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import data
from ..collect import CollectionConfig, collect
from ..robot import OBS_SLICES, RobotParams
from . import artefacts

DATA_TOLERANCE = 1e-4  # mm, mm/s, rad: float32 storage rounding of numbers of up to a few hundred
FLIP_TOLERANCE = 1e-2  # ... in a session with an encoder flip (measured effect: 1.8e-3 mm/s on the actions,
#   9.2e-5 mm on the noise-free tip)
MAX_FLIP_FRACTION = 0.01  # rows with an encoder flip allowed (measured 0.09 % on portable kernels, none natively)


def make_dataset(cfg: CollectionConfig, out, command: str = "") -> data.Dataset:
    """Collect a dataset with cfg and save it atomically to out."""
    dataset = data.from_collection(collect(cfg), command=command)
    data.save(dataset, out)
    return dataset


def shown(path) -> str:
    """A path as recorded in the figures' JSON: relative to the repository when inside it."""
    try:
        return str(Path(path).resolve().relative_to(artefacts.REPO))
    except ValueError:
        return str(path)


def _whole_counts(d: np.ndarray, count: float) -> np.ndarray:
    """Elementwise: a difference d is a whole, non-zero number of encoder counts (to storage rounding)."""
    n = np.round(d / count)
    return (n != 0) & (np.abs(d - n * count) <= DATA_TOLERANCE)


def compare_datasets(shipped: data.Dataset, regenerated: data.Dataset,
                     params: RobotParams = RobotParams()) -> dict:
    """How a regenerated dataset differs from the shipped one. Returns
      max_abs_difference: over every number, except motor readings that differ by whole encoder counts (inf when
        the shapes differ);
      encoder_flip_rows, flip_sessions: rows whose motor readings differ by whole counts, and their sessions;
      matches: the indices equal; every motor reading within DATA_TOLERANCE or whole counts off; every other
        number of a session without a flip within DATA_TOLERANCE, of a session with one within FLIP_TOLERANCE;
        flips in at most MAX_FLIP_FRACTION of the rows."""
    a, b = shipped.arrays(), regenerated.arrays()
    if any(a[k].shape != b[k].shape for k in a) or not all(np.array_equal(a[k], b[k]) for k in ("session", "step")):
        return {"max_abs_difference": float("inf"), "encoder_flip_rows": 0, "flip_sessions": [], "matches": False}
    signed = {k: b[k].astype(np.float64) - a[k].astype(np.float64) for k in ("obs", "action", "reference", "true_pose")}
    diff = {k: np.abs(d) for k, d in signed.items()}
    flip = np.zeros(len(a["obs"]), bool)
    readings_ok = True
    for name, count in (("motor_mm", params.encoder_resolution_mm),
                        ("motor_velocity_mm_s", params.encoder_resolution_mm / params.dt_s)):
        cols = OBS_SLICES[name]
        counts = _whole_counts(signed["obs"][:, cols], count)
        flip |= counts.any(1)
        readings_ok &= bool((counts | (diff["obs"][:, cols] <= DATA_TOLERANCE)).all())  # whole counts or rounding
        diff["obs"][:, cols] = np.where(counts, 0.0, diff["obs"][:, cols])
    row = np.max([d.max(1) for d in diff.values()], axis=0)  # (N,) the largest other difference per row
    sessions = np.unique(a["session"][flip])
    in_flipped = np.isin(a["session"], sessions)
    within = np.where(in_flipped, row <= FLIP_TOLERANCE, row <= DATA_TOLERANCE)
    return {"max_abs_difference": float(row.max(initial=0.0)), "encoder_flip_rows": int(flip.sum()),
            "flip_sessions": [int(s) for s in sessions],
            "matches": bool(readings_ok and within.all() and flip.sum() <= MAX_FLIP_FRACTION * len(flip))}


def check_shipped_dataset(path=None) -> dict:
    """Regenerate the sample dataset (default: the shipped one) from its own stored config and compare it with
    the file (`compare_datasets`); regenerate_s: the collection's time, s."""
    path = path or artefacts.path(artefacts.DATASET)
    shipped = data.load(path)
    cfg = CollectionConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in shipped.meta["collection"].items()})
    t0 = time.perf_counter()
    regenerated = data.from_collection(collect(cfg))
    seconds = time.perf_counter() - t0
    return {"path": shown(path), "steps": int(shipped.obs.shape[0]), "sessions": len(shipped.session_ids),
            **compare_datasets(shipped, regenerated), "regenerate_s": seconds}


def criterion() -> dict:
    """What `matches` means, as stored beside it in figures/results.json."""
    return {"tolerance": DATA_TOLERANCE, "tolerance_in_a_session_with_a_flip": FLIP_TOLERANCE,
            "max_encoder_flip_fraction": MAX_FLIP_FRACTION}
