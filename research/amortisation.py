"""How much of the gap between the policy and what the robot allows is the policy's training budget and size?

The shipped augmented policy is small next to the paper's (an MLP of 2 x 128 against 4 x 1024 with LayerNorm and
dropout 0.3; batch 32 against 256; N_p 100 against 250; 600 iterations). This script changes one of those at a
time from the shipped augmented configuration (LEVERS), trains each with two training seeds as one stack, and
measures every policy on the robot:

- first on the tuning figure eight at 23 / 38 / 58 mm/s (the criterion every shipped choice was made by: the
  step-weighted position error), never on a test letter;
- then, reported and not used to choose, on Table I's 15 letter-speed pairs.

Chosen before any lever was trained, and written here: LEVERS, SEEDS = (0, 1)
FOLLOW_UP_SEEDS = (2, 3, 4)  # for a lever that helped on SEEDS for each lever (the shipped
configuration uses every seed the package ships, 0-9), the figure eight and Table I's pairs as above, and a lever
"helps" only when the interval of its seed mean on the figure eight lies below the shipped mean. With two seeds
an interval is wide; this is a first pass that says which levers deserve more seeds, not a verdict: a lever
that helps is then trained with seeds 2-4 as well (`--seeds 2 3 4`, FOLLOW_UP_SEEDS) and reported over all five.

Checkpoints are named by content (`registry.checkpoint`) in --workdir (a rerun resumes or only evaluates); a
lever point the package ships (N_p = 250 at seed 0 is a Fig. 5 sweep policy) is that file. It prints figures and
writes --out (JSON); it asserts nothing.

    python research/amortisation.py [--levers shipped batch_256 ...] [--workdir build/amortisation]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import trajectories
from tdcr_lite.evaluation import summarise, track_many
from tdcr_lite.paper import artefacts, config, registry, training
from studies.policy_stack import train_stacks
from studies import seeds
from studies.tuning import TUNING
from tdcr_lite.deployment import load_controller
from tdcr_lite.policy import PolicyConfig, load_policy
from tdcr_lite.runtime import show_progress

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import interval, multiples, run_recorded

SEEDS = (0, 1)
FOLLOW_UP_SEEDS = (2, 3, 4)  # for a lever that helped on SEEDS
BASE_POLICY, _SHIPPED_TRAIN = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
BASE_TRAIN = config.SHIPPED_HORIZON.applied(_SHIPPED_TRAIN)  # the augmented configuration at N_p = 100, where the study ran

# lever -> (PolicyConfig, PolicyTrainConfig): one change from the shipped augmented configuration
LEVERS = {
    "shipped": (BASE_POLICY, BASE_TRAIN),
    "width_256x3": (dataclasses.replace(BASE_POLICY, hidden=256, layers=3), BASE_TRAIN),
    "paper_network": (PolicyConfig.paper(**{k: getattr(BASE_POLICY, k) for k in (
        "lookahead", "use_state", "position_only", "state_dim", "reference_encoding")}), BASE_TRAIN),  # 4 x 1024
    "batch_256": (BASE_POLICY, dataclasses.replace(BASE_TRAIN, batch_size=256)),
    "horizon_250": (BASE_POLICY, dataclasses.replace(BASE_TRAIN, horizon_steps=250)),
    "iterations_x3": (BASE_POLICY, dataclasses.replace(BASE_TRAIN, iterations=3 * BASE_TRAIN.iterations)),  # the
    #   cosine schedule stretched over them; validation keeps the best iteration
    "lr_3e-3": (BASE_POLICY, dataclasses.replace(BASE_TRAIN, lr=3e-3)),
}

logger = logging.getLogger(__name__)


def runs(lever: str, workdir: Path, chosen=SEEDS, iterations: int | None = None) -> dict:
    """{seed: (checkpoint, PolicyConfig, PolicyTrainConfig, "gru")} of one lever at the seeds `chosen`; the
    shipped configuration over every seed of the package's seed study. iterations: another training length (a
    smoke run; its policies are named by it, so never a shipped one)."""
    pcfg, tcfg = LEVERS[lever]
    if iterations is not None:
        tcfg = dataclasses.replace(tcfg, iterations=iterations, val_every=iterations, checkpoint_every=iterations)
    chosen = seeds.ARMS["augmented"].seeds if lever == "shipped" and iterations is None else chosen
    return {s: registry.entry(pcfg, dataclasses.replace(tcfg, seed=s), "gru", workdir) for s in chosen}


def train(lever: str, workdir: Path, chosen=SEEDS, iterations: int | None = None) -> None:
    todo = {f"{lever} seed {s}": spec for s, spec in runs(lever, workdir, chosen, iterations).items()
            if Path(spec[0]).parent == workdir}  # never retrain one the package ships
    if todo:
        t0 = time.perf_counter()
        train_stacks(todo, progress=False)
        logger.info(f"{lever}: trained {len(todo)} in {time.perf_counter() - t0:.0f} s")


def measure(path, model) -> dict:
    """One checkpoint: step-weighted position errors (mm) on the figure eight and on Table I's pairs, per speed
    and on average, and its training seconds."""
    ctrl = load_controller(artefacts.path(path), model)
    eight = summarise(track_many(ctrl, [trajectories.letter(TUNING[0], v) for v in trajectories.SPEEDS_MM_S]))
    letters = summarise(track_many(ctrl, trajectories.test_references()))
    meta = load_policy(artefacts.path(path))[1]["meta"]
    stack = len(meta.get("stack_seeds", [0]))  # trained as one of a stack: its share of the stack's time
    return {"figure8_mm": {k: v["position_mm"] for k, v in eight.items()},
            "letters_mm": {k: v["position_mm"] for k, v in letters.items()},
            "training_seconds": meta.get("training_seconds"), "stack_size": stack,
            "val_objective": meta.get("val_objective")}


def main(argv=None) -> None:
    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levers", nargs="+", choices=sorted(LEVERS), default=list(LEVERS))
    ap.add_argument("--workdir", type=Path, default=Path("build") / "amortisation")
    ap.add_argument("--out", type=Path, default=Path("build") / "amortisation" / "results.json")
    ap.add_argument("--train-only", action="store_true", help="train (or resume) and stop")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS),
                    help=f"training seeds of each lever (the first pass: {list(SEEDS)}; a lever that helped: "
                         f"{list(SEEDS + FOLLOW_UP_SEEDS)})")
    ap.add_argument("--iterations", type=int, help="override the training length (a quick smoke run)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    args.workdir.mkdir(parents=True, exist_ok=True)
    for lever in args.levers:
        train(lever, args.workdir, args.seeds, args.iterations)
    if args.train_only:
        return
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    model = training.shipped_surrogate()
    for lever in args.levers:
        per_seed = results.setdefault(lever, {})
        for s, (path, *_) in runs(lever, args.workdir, args.seeds, args.iterations).items():
            if str(s) not in per_seed:
                per_seed[str(s)] = {"checkpoint": str(path), **measure(path, model)}
                args.out.write_text(json.dumps(results, indent=1))
        eight = [r["figure8_mm"]["average"] for r in per_seed.values()]
        letters = [r["letters_mm"]["average"] for r in per_seed.values()]
        by_speed = np.mean([[e for k, e in r["letters_mm"].items() if k != "average"] for r in per_seed.values()], 0)
        print(f"{lever:14s} figure eight {np.mean(eight):6.2f} mm {interval(eight)}  letters {np.mean(letters):6.2f}"
              f" mm {interval(letters)} ({multiples(by_speed)})  per seed {[round(e, 2) for e in eight]} / "
              f"{[round(e, 2) for e in letters]}"
              f"  training {np.mean([(r['training_seconds'] or 0) / r.get('stack_size', 1) for r in per_seed.values()]):.0f}"
              " s per policy", flush=True)


if __name__ == "__main__":
    run_recorded(main, __file__)
