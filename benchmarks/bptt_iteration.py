"""Seconds per BPTT training iteration at the shipped sizes, and where they go (prints figures).

    python benchmarks/bptt_iteration.py [--horizons 100 250] [--batch 32] [--iterations 20] [--threads 1] [--profile]

One iteration of `train_policy.train` for the shipped augmented configuration (B = 32 unless --batch, the shipped
tiny surrogate frozen, the 2 x 128 MLP policy, N_i = 50, N_r = 50), at each N_p: building the augmented window
(`train_policy.make_window`: the data and section III's augmentation, what augmentation costs), the rollout
(`bptt.rollout`, forward), backward with gradient clipping and the Adam step. Median over --iterations after two
warm-up iterations. --profile prints torch.profiler's table of one iteration at the first horizon.
"""
from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np
import torch

from tdcr_lite import bptt, data
from tdcr_lite.policy import Policy
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.config import SHIPPED
from tdcr_lite.paper.training import shipped_surrogate
from tdcr_lite.runtime import configure_threads
from tdcr_lite.train_policy import make_window


def setup(n_p: int, batch: int | None = None):
    dataset, model = data.load(artefacts.path(artefacts.DATASET)), bptt.frozen(shipped_surrogate())
    pcfg, tcfg = SHIPPED["augmented"].policy, SHIPPED["augmented"].train
    pcfg, tcfg = replace(pcfg, state_dim=model.config.hidden), replace(tcfg, horizon_steps=n_p)
    if batch is not None:
        tcfg = replace(tcfg, batch_size=batch)
    split = data.split_sessions(dataset.session_ids, seed=tcfg.split_seed)
    torch.manual_seed(0)
    policy = Policy(pcfg, data.normalization(dataset, split["train"])).train()
    opt = torch.optim.Adam(policy.parameters(), lr=tcfg.lr)
    starts = data.window_starts(dataset, split["train"], tcfg.warmup_steps + n_p + pcfg.lookahead)
    return dataset, model, policy, opt, pcfg, tcfg, starts


def iteration(dataset, model, policy, opt, pcfg, tcfg, starts, rng) -> dict:
    """One training iteration, timed in parts (s)."""
    t0 = time.perf_counter()
    window = make_window(dataset, rng.choice(starts, tcfg.batch_size), tcfg, pcfg.lookahead, pcfg.position_only,
                         seed=int(rng.integers(2**31)))
    t1 = time.perf_counter()
    objective = bptt.rollout(policy, model, window, tcfg.horizon_steps, tcfg.weights()).objective
    t2 = time.perf_counter()
    opt.zero_grad(set_to_none=True)
    objective.backward()
    torch.nn.utils.clip_grad_norm_(policy.parameters(), tcfg.grad_clip)
    opt.step()
    t3 = time.perf_counter()
    return {"window_s": t1 - t0, "forward_s": t2 - t1, "backward_s": t3 - t2, "total_s": t3 - t0}


def measure(n_p: int, iterations: int, batch: int | None = None) -> dict:
    parts = setup(n_p, batch)
    rng = np.random.default_rng(0)
    for _ in range(2):
        iteration(*parts, rng)
    runs = [iteration(*parts, rng) for _ in range(iterations)]
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def profile(n_p: int) -> None:
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    parts = setup(n_p)
    rng = np.random.default_rng(0)
    iteration(*parts, rng)
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        iteration(*parts, rng)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--horizons", type=int, nargs="+", default=[100, 250], help="N_p values, steps")
    p.add_argument("--batch", type=int, default=None, help="windows per iteration (default: the shipped 32)")
    p.add_argument("--iterations", type=int, default=20, help="timed iterations per horizon")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--profile", action="store_true", help="print a torch.profiler table of one iteration")
    args = p.parse_args(argv)
    configure_threads(args.threads)
    for n_p in args.horizons:
        r = measure(n_p, args.iterations, args.batch)
        print(f"N_p = {n_p:3d}: {r['total_s']:.3f} s per iteration (window {r['window_s']:.3f}, forward "
              f"{r['forward_s']:.3f}, backward and Adam {r['backward_s']:.3f}), median of {args.iterations}")
    if args.profile:
        profile(args.horizons[0])


if __name__ == "__main__":
    main()
