"""Does augmentation teach recovery? (the paper's explanation of why it helps)

The paper credits augmentation with "an implicit recovery mechanism against trajectory deviations". This script
starts each controller away from the reference, without the usual settle: the robot is pre-positioned (nominal IK)
at the first reference point shifted by --offset-mm in the drawing plane, and tracking starts at once. It prints
the mean position error (mm, on the robot) over the first 2 s and over the rest of the run, for the shipped
augmented and non-augmented policies and the feedback-only and hybrid Jacobian at their swept gains (read from
figures/jacobian_sweep.json, the main job's sweep),
on O and the line at 23 and 58 mm/s, beside the same runs started on the reference (offset 0, the usual 2 s settle).
It prints figures; it asserts nothing. About 2 min.

    python research/recovery_from_offset.py [--offset-mm 20]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import trajectories
from tdcr_lite.paper import table1
from tdcr_lite.evaluation import track
from tdcr_lite.robot import RobotParams

FIRST_S = 2.0  # s, the recovery window


def started_off(ref: trajectories.Reference, offset_mm: float) -> trajectories.Reference:
    """The same reference with the pre-positioning configuration moved offset_mm diagonally in the drawing plane."""
    _, u, w = trajectories.drawing_plane()
    p0 = ref.poses[0, :3] + offset_mm * (u + w) / np.sqrt(2)
    xi0, _ = trajectories.solve_path_ik(p0[None], w_smooth=0.0, iterations=20)
    return dataclasses.replace(ref, config=np.concatenate([xi0, ref.config[1:]]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--offset-mm", type=float, default=20.0)
    ap.add_argument("--sweep", default="figures/jacobian_sweep.json", help="the Jacobian sweep the gains come from")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a busy 2-core machine)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    sweep = json.loads(Path(args.sweep).read_text())
    controllers = table1.controllers(sweep, names=["augmented", "non_augmented"],
                                            jacobian_modes=("feedback", "hybrid"))
    first = int(round(FIRST_S / RobotParams().dt_s))
    for offset in (0.0, args.offset_mm):
        for name in ("O", "line"):
            for speed in (23.0, 58.0):
                ref = trajectories.letter(name, speed)
                start = started_off(ref, offset) if offset else ref
                cells = []
                for label, ctrl in controllers.items():
                    r = track(ctrl, start, settle_s=0.0 if offset else 2.0)
                    e = np.linalg.norm(r.tip_mm - ref.poses[:-1, :3], axis=1)
                    cells.append(f"{label} {e[:first].mean():5.1f} / {e[first:].mean():5.1f}")
                print(f"offset {offset:4.1f} mm, {name}@{speed:g} mm/s (first {FIRST_S:g} s / rest, mm): "
                      + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
