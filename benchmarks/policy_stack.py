"""Training K policies as one stack against training them one after another (prints figures).

    python benchmarks/policy_stack.py [--stacks 1 5 10] [--iterations 20] [--threads 1]

For each K: `policy_stack.train_seeds` with seeds 0..K-1 of the shipped augmented configuration (N_p = 100,
batch 32), timed over `--iterations` and over 2 iterations (each the faster of `--repeats` runs); their difference
divided by the extra iterations is the time of one steady iteration (loading, the validation windows and the last
validation cancel out). Printed:
seconds per stack iteration, per policy iteration, and the stack's time against K single trainings (K x the
K = 1 figure). Checkpoints go to a temporary folder.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from tdcr_lite import data, surrogate
from tdcr_lite.paper import artefacts, config
from tdcr_lite.runtime import configure_threads
from studies.policy_stack import train_seeds


def seconds(dataset, model, k: int, iterations: int, folder: Path) -> float:
    """Wall time (s) of a fresh K-stack training of `iterations` iterations (validation only at the end)."""
    policy_config, train_config = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
    cfg = replace(train_config, iterations=iterations, val_every=10**6, checkpoint_every=10**6)
    outs = [folder / f"k{k}_it{iterations}_seed{s}.pt" for s in range(k)]
    t0 = time.perf_counter()
    train_seeds(dataset, model, policy_config, cfg, list(range(k)), outs, resume=False, progress=False)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stacks", type=int, nargs="+", default=[1, 5, 10], help="stack sizes K (1 first)")
    parser.add_argument("--iterations", type=int, default=20, help="timed iterations per stack (> 2)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per timing; the fastest counts")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args(argv)
    if args.iterations <= 2:
        parser.error(f"--iterations: expected more than 2, got {args.iterations}")
    configure_threads(args.threads)
    dataset = data.load(artefacts.path(artefacts.DATASET))
    model = surrogate.load(artefacts.path(artefacts.SURROGATE))[0]
    print(f"{'K':>3} {'s / stack iteration':>20} {'s / policy iteration':>21} {'stack / K single':>17}")
    single = None
    with tempfile.TemporaryDirectory() as folder:
        for k in args.stacks:
            long, short = (min(seconds(dataset, model, k, n, Path(folder)) for _ in range(args.repeats))
                           for n in (args.iterations, 2))
            per_iteration = (long - short) / (args.iterations - 2)
            single = per_iteration if single is None and k == 1 else single
            ratio = f"{per_iteration / (k * single):17.2f}" if single else f"{'-':>17}"
            print(f"{k:3d} {per_iteration:20.3f} {per_iteration / k:21.3f} {ratio}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
