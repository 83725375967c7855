"""How much of Table I is the training seed? (the augmented / non-augmented ratios)

Table I compares one trained policy per row. This script retrains the shipped configurations (`config.SHIPPED`,
through the shipped surrogate, on the shipped data) with other training seeds (`PolicyTrainConfig.seed`: the
initial weights, the window sampling and the augmentation draws; the session split stays), evaluates every
policy on the 15 trajectory-speed pairs on the robot, and prints each policy's errors, the spread per row, and the
augmented / non-augmented ratio per speed for every seed pairing. The shipped seed (0) is the shipped checkpoint,
evaluated as is. It prints figures; it asserts nothing. The extra seeds of one configuration train together as one
stack (`train_policy.train_seeds`; `python benchmarks/policy_stack.py` measures what that saves); checkpoints go to
--workdir (a rerun resumes or only evaluates).

    python research/policy_seeds.py [--names augmented non_augmented] [--seeds 0 1 2] [--workdir DIR]
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import trajectories
from tdcr_lite.paper import config, registry, training
from tdcr_lite.evaluation import evaluate_all
from tdcr_lite.deployment import load_controller


def checkpoint_for(name: str, seed: int, workdir: Path) -> tuple[str, object, object]:
    """A shipped configuration at another training seed: the package's checkpoint where it ships one, else one in
    workdir (`registry.checkpoint`)."""
    _, pcfg, tcfg = config.SHIPPED[name]
    return registry.entry(pcfg, dataclasses.replace(tcfg, seed=seed), "gru", workdir)[:3]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--names", nargs="+", choices=sorted(config.SHIPPED), default=["augmented", "non_augmented"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--workdir", type=Path, default=Path("build") / "policy_seeds")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a busy 2-core machine)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    args.workdir.mkdir(parents=True, exist_ok=True)
    runs = {(n, s): checkpoint_for(n, s, args.workdir) for n in args.names for s in args.seeds}
    ours = {f"{n} seed {s}": run for (n, s), run in runs.items() if Path(run[0]).parent == args.workdir}
    training.train_configs(ours, progress=False, log=lambda *a: None, stack=True)  # never retrain a shipped one
    model = training.shipped_surrogate()
    references = trajectories.test_references()
    errors = {}  # (name, seed) -> [pos mm at 23, 38, 58, average]
    for (name, seed), (path, _, _) in runs.items():
        _, summary = evaluate_all(load_controller(config.path(path), model), references)
        errors[name, seed] = [v["position_mm"] for v in summary.values()]
        print(f"{name:14s} seed {seed}: " + " / ".join(f"{e:.2f}" for e in errors[name, seed])
              + f" mm ({' / '.join(str(k) for k in summary)}); orientation "
              + " / ".join(f"{v['orientation_deg']:.1f}" for v in summary.values()) + " deg", flush=True)
    for name in args.names:
        e = np.array([errors[name, s] for s in args.seeds])
        print(f"{name:14s} over seeds {args.seeds}: mean " + " / ".join(f"{m:.2f}" for m in e.mean(0))
              + ", min-max " + " / ".join(f"{lo:.2f}-{hi:.2f}" for lo, hi in zip(e.min(0), e.max(0))) + " mm")
    if {"augmented", "non_augmented"} <= set(args.names):
        ratios = np.array([np.divide(errors["augmented", a], errors["non_augmented", b])
                           for a, b in itertools.product(args.seeds, args.seeds)])
        print("augmented / non-augmented over every seed pairing (23 / 38 / 58 / average): min "
              + " / ".join(f"{r:.2f}" for r in ratios.min(0)) + ", median "
              + " / ".join(f"{r:.2f}" for r in np.median(ratios, 0)) + ", max "
              + " / ".join(f"{r:.2f}" for r in ratios.max(0)))


if __name__ == "__main__":
    main()
