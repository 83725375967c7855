"""Does the shipped alpha of eq. (9) hold at the shipped N_p = 100 when chosen over training seeds?

The shipped alphas (augmented 0.001111, Dataset Ref 0.0003704) were chosen by `tuning.py` from one training seed
per candidate on the figure eight, and `tdcr-lite seed-tuning` chose alpha again over three seeds only at the
paper's N_p = 250. This script applies seed tuning's rule at N_p = 100, the horizon the package ships.

Chosen before any of its new policies was trained, and written here: the two arms and their grids are seed
tuning's (`seed_tuning.GRID`: the shipped value and one step of the tuning grid either side), every candidate at
`config.short_horizon` (N_p = 100) with its alpha replaced; seeds 0, 1, 2; the criterion seed tuning's: the lowest
mean over the seeds of the step-weighted position error on the tuning set (figure eight, square, triangle) at the
three speeds, on the robot with Table I's protocol. A grid edge that wins is reported as such (no extension in this
pass). Candidates the package already holds (the shipped seeds, the one-seed tuning's seed 0) are those
checkpoints; the others train into --workdir. It prints figures; it asserts nothing.

    python research/alpha_np100.py [--arms augmented non_augmented] [--workdir data_sample/tuning]
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import summarise, track_many
from tdcr_lite.paper import config, registry, seed_tuning, training

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import interval

ARMS = ("augmented", "non_augmented")
SEEDS = (0, 1, 2)


def candidates(arm: str, workdir: Path, seeds=SEEDS, iterations: int | None = None) -> dict:
    """{(alpha, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, kind)} of one arm at N_p = 100 (iterations:
    another training length, a smoke run; its policies are named by it, so never one the package holds)."""
    _, pcfg, tcfg, kind = training.entry(arm)
    base = config.short_horizon(tcfg)
    if iterations is not None:
        base = replace(base, iterations=iterations, val_every=iterations, checkpoint_every=iterations)
    return {(alpha, seed): registry.entry(pcfg, replace(base, action_weight=alpha, seed=seed), kind, workdir)
            for alpha in seed_tuning.GRID[arm] for seed in seeds}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS))
    ap.add_argument("--workdir", type=Path, default=config.path(config.TUNING_DIR))
    ap.add_argument("--out", type=Path, default=Path("build") / "alpha_np100.json")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--iterations", type=int, help="override the training length (a quick smoke run)")
    ap.add_argument("--train-only", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    specs = {arm: candidates(arm, args.workdir, args.seeds, args.iterations) for arm in args.arms}
    todo = {f"{arm} alpha {a:g} seed {s}": spec for arm in args.arms for (a, s), spec in specs[arm].items()
            if not training.trained(spec[0], spec[2], spec[1])}
    if todo:
        training.train_configs(todo, progress=False, log=lambda *a: None, stack=True)
    if args.train_only:
        return
    model, refs = training.shipped_surrogate(), seed_tuning.tuning_references()

    def key(arm, alpha, seed):
        return f"{arm} {alpha:g} {seed}" + (f" it{args.iterations}" if args.iterations else "")

    for arm in args.arms:
        for (alpha, seed), (path, *_) in specs[arm].items():
            if key(arm, alpha, seed) not in results:
                summary = summarise(track_many(load_controller(config.path(path), model), refs))
                results[key(arm, alpha, seed)] = {"checkpoint": str(path), "tuning_set_mm": summary["average"]["position_mm"]}
                args.out.parent.mkdir(parents=True, exist_ok=True)
                args.out.write_text(json.dumps(results, indent=1))
        means = {}
        for alpha in seed_tuning.GRID[arm]:
            per_seed = [results[key(arm, alpha, s)]["tuning_set_mm"] for s in args.seeds]
            means[alpha] = float(np.mean(per_seed))
            print(f"{arm:14s} alpha {alpha:<9g} tuning set {means[alpha]:6.2f} mm "
                  f"{np.round(interval(per_seed), 2).tolist()}  per seed {[round(e, 2) for e in per_seed]}")
        best = min(means, key=means.get)
        edge = " (a grid edge)" if best in (min(means), max(means)) else ""
        print(f"{arm:14s} chosen alpha {best:g}{edge}; shipped {training.entry(arm)[2].action_weight:g}")


if __name__ == "__main__":
    main()
