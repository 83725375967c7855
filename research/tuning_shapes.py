"""Why does the augmented policy beat the position-tuned Jacobian on the tuning figure eight, yet lose to it on the
letters at 23 and 38 mm/s? (Table I's augmented / best Jacobian ratio)

Every shipped choice was made on the figure eight, a 90 x 50 mm curve without corners; the test letters are
120 mm tall and have corners. This script tracks shapes that are not test letters, each changing one of those
two things, with the Table I controllers (the shipped augmented and Dataset Ref policies, the hybrid Jacobian at
its pose- and position-tuned settings), at the three speeds, on the robot with Table I's start protocol:

    figure8        the tuning trajectory itself
    figure8_tall   the same curve stretched to the letters' height (90 x 120 mm)
    rectangle      the letters' bounding box, 80 x 120 mm: four corners, straight sides

It prints how near the data come to each shape, each controller's position error per shape and speed, how the
error develops along the path at the slowest speed, and the augmented / Jacobian ratios. It asserts
nothing; it trains nothing (about 2 min on one core).

    python research/tuning_shapes.py [--shapes figure8 figure8_tall rectangle] [--variants iterations_x2 ...]

--policies tracks other shipped or ablation policies too; --variants also trains levers on the shipped augmented configuration (VARIANTS; about 4 min per 600 iterations)
into --workdir and tracks them beside the shipped controllers.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import data, reference_files, trajectories
from tdcr_lite.evaluation import summarise, track_many
from tdcr_lite.paper import artefacts, config, training
from tdcr_lite.paper.coverage import coverage
from tdcr_lite.paper.table1 import controllers
from tdcr_lite.robot import RobotParams
from tdcr_lite.deployment import load_controller

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import run_recorded

LETTER_HEIGHT_MM = 120.0  # the test letters' height in their plane (trajectories.letter_strokes)


def _walk(p: float):
    return lambda cfg: dataclasses.replace(cfg, augmentation=dataclasses.replace(cfg.augmentation, step_probability=p))


# Levers on the shipped augmented configuration, each trained (or resumed) into --workdir with --variants.
VARIANTS = {
    "iterations_x2": lambda cfg: dataclasses.replace(cfg, iterations=2 * cfg.iterations),
    "walk_p0.01": _walk(0.01),  # the random walk's p_step x 10: a jump every 100 steps per dimension
}


def strokes(name: str) -> np.ndarray:
    """A shape as a 2-D polyline (N, 2) mm in the letters' plane (u right, w up, the letters' base at w = 0)."""
    if name == "figure8":
        return trajectories.letter_strokes("figure8")
    if name == "figure8_tall":
        a = np.linspace(0, 2 * math.pi, 200)
        return np.stack([45 * np.sin(a), LETTER_HEIGHT_MM / 2 + LETTER_HEIGHT_MM * np.sin(a) * np.cos(a)], -1)
    if name == "rectangle":
        h = LETTER_HEIGHT_MM
        return np.array([[-40.0, 0.0], [40.0, 0.0], [40.0, h], [-40.0, h], [-40.0, 0.0]])
    raise ValueError(f"unknown shape {name!r}; expected figure8, figure8_tall or rectangle")


def reference(name: str, speed_mm_s: float, params: RobotParams = RobotParams()) -> trajectories.Reference:
    """The shape at a tip speed, placed and oriented as the letters are (the tuning figure eight is the letter)."""
    if name == "figure8":
        return trajectories.letter(name, speed_mm_s, params)
    plane2d = trajectories.resample(strokes(name), speed_mm_s * params.dt_s) - [0.0, LETTER_HEIGHT_MM / 2]
    origin, u, w = trajectories.drawing_plane(params)
    points = origin + plane2d[:, :1] * u + plane2d[:, 1:] * w
    ref = trajectories.reference_from_positions(points, name, speed_mm_s, params)
    reference_files.check_reference(ref.poses, params)  # never a reference the robot cannot reach
    return ref


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=["figure8", "figure8_tall", "rectangle"])
    ap.add_argument("--policies", nargs="*", default=[], choices=sorted({*config.SHIPPED, *config.ABLATION}),
                    help="shipped or ablation policies to track beside the augmented and Dataset Ref ones")
    ap.add_argument("--variants", nargs="*", choices=sorted(VARIANTS), default=[])
    ap.add_argument("--workdir", type=Path, default=Path("build") / "tuning_shapes")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a busy 2-core machine)")
    ap.add_argument("--speeds", type=float, nargs="+", default=list(trajectories.SPEEDS_MM_S),
                    help="tip speeds, mm/s, slowest first (default: the letters' three; a smoke run: one)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    sweep = json.loads((artefacts.path(artefacts.FIGURES) / "jacobian_sweep.json").read_text())
    ctrls = controllers(sweep, names=("augmented", "non_augmented"), jacobian_modes=("hybrid",))
    path, pcfg, tcfg, _ = training.entry("augmented")
    tcfg = config.SHIPPED_HORIZON.applied(tcfg)  # the variants vary the configuration at N_p = 100, where the study ran
    variants = {f"augmented_{v}": (args.workdir / f"policy_augmented_{v}.pt", pcfg, VARIANTS[v](tcfg))
                for v in args.variants}
    training.train_configs(variants, progress=False)
    model = training.shipped_surrogate()
    ctrls.update({name: load_controller(run[0], model) for name, run in variants.items()})
    for name in args.policies:
        path, _, _, kind = training.entry(name)
        ctrls[name] = load_controller(artefacts.path(path), training.shipped_surrogate(kind))
    speeds = sorted(args.speeds)
    refs = [reference(s, v) for s in args.shapes for v in speeds]
    errors, profiles = {}, {}  # (controller, shape) -> [mm at 23, 38, 58, average]; -> mm per tenth of the path
    for name, ctrl in ctrls.items():
        results = track_many(ctrl, refs)
        for r, ref in zip(results, refs):
            if r.speed_mm_s == speeds[0]:
                err = np.linalg.norm(r.tip_mm - ref.poses[1:, :3], axis=1)
                profiles[name, r.name] = [float(part.mean()) for part in np.array_split(err, 10)]
        for shape in args.shapes:
            summary = summarise([r for r in results if r.name == shape])
            errors[name, shape] = [v["position_mm"] for v in summary.values()]
    dataset = data.load(artefacts.path(artefacts.DATASET))
    for shape in args.shapes:
        ref = next(r for r in refs if r.name == shape)  # the slowest speed's: its points every 0.46 mm
        c = coverage(ref.poses[::5, :3], ref.config[::5], dataset)
        print(f"{shape:13s} nearest data sample: tip median {c['tip_median_mm']:.1f}, max {c['tip_max_mm']:.1f} mm; "
              f"motors median {c['motor_median_mm']:.1f}, max {c['motor_max_mm']:.1f} mm")
    print(f"position error (mm) at {' / '.join(f'{v:g}' for v in speeds)} mm/s / step-weighted average")
    for shape in args.shapes:
        for name in ctrls:
            print(f"  {shape:13s} {name:26s} " + " / ".join(f"{e:6.2f}" for e in errors[name, shape]))
        for name in ("augmented", "jacobian_hybrid_position"):
            print(f"  {shape:13s} {name:26s} at {speeds[0]:g} mm/s, mean over each tenth of the path: "
                  + " ".join(f"{e:.1f}" for e in profiles[name, shape]))
        for jac in ("jacobian_hybrid", "jacobian_hybrid_position"):
            ratio = np.divide(errors["augmented", shape], errors[jac, shape])
            print(f"  {shape:13s} augmented / {jac:14s} " + " / ".join(f"{r:6.2f}" for r in ratio))


if __name__ == "__main__":
    run_recorded(main, __file__)
