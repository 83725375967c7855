"""Cost of generating augmented references against one BPTT iteration (prints figures; asserts nothing).

    python benchmarks/augmentation_cost.py [--batch 256] [--steps 250] [--lookahead 50] [--repeats 3]

The BPTT iteration is a stand-in of the shape of eq. (7)-(11) until the policy module exists: the shipped tiny
surrogate, frozen, in the loop with a 2 x 128 MLP policy reading (o_t, h_t, a_{t-1}, r_t); warm-up of 50 steps
without gradient, N_p steps with it, backward and an Adam step. Best of several repeats.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from tdcr_lite import data, surrogate
from tdcr_lite.actions import constrain_action
from tdcr_lite.augmentation import AugmentationConfig, augment
from tdcr_lite.runtime import configure_threads


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--steps", type=int, default=250, help="N_p")
    p.add_argument("--lookahead", type=int, default=50, help="N_r")
    p.add_argument("--warmup", type=int, default=50, help="N_i")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    configure_threads(args.threads)
    ds = data.load("data_sample/tdcr_sample.npz")
    model, _ = surrogate.load("data_sample/surrogate_tiny.pt")
    model.requires_grad_(False)
    B, n_p, n_r, n_i = args.batch, args.steps, args.lookahead, args.warmup
    starts = data.window_starts(ds, data.split_sessions(ds.session_ids)["train"], n_i + n_p + n_r + 1)
    starts = np.random.default_rng(0).choice(starts, B)
    obs = torch.as_tensor(ds.obs[starts[:, None] + np.arange(n_i + n_p + n_r + 1)])
    act = torch.as_tensor(ds.action[starts[:, None] + np.arange(n_i)])
    base = obs[:, n_i - 1:, 18:24].double()

    seconds_aug = best_of(lambda: augment(base, AugmentationConfig(), seed=0), args.repeats)

    hidden = model.config.hidden
    policy = torch.nn.Sequential(torch.nn.Linear(24 + hidden + 9 + 6 * n_r, 128), torch.nn.ELU(),
                                 torch.nn.Linear(128, 128), torch.nn.ELU(), torch.nn.Linear(128, 9))
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4)
    refs = augment(base, AugmentationConfig(), seed=0)[0].float()

    def bptt_iteration():
        with torch.no_grad():
            h = model.filter(obs[:, : n_i - 1], act[:, : n_i - 1])
        o, a_prev, loss = obs[:, n_i - 1], act[:, n_i - 2], 0.0
        for t in range(n_p):
            r = refs[:, t: t + n_r].flatten(1)
            a = constrain_action(a_prev + policy(torch.cat([o, h[:, -1], a_prev, r], -1)))
            h, o = model.step(h, o, a)
            loss = loss + 0.001 * ((o[:, 18:21] - refs[:, t, :3]) ** 2).sum(-1).mean() + 10 * ((a - a_prev) ** 2).mean()
            a_prev = a
        opt.zero_grad()
        (loss / n_p).backward()
        opt.step()

    seconds_bptt = best_of(bptt_iteration, args.repeats)
    print(f"augmented references, batch {B} x {n_p + n_r} frames: {seconds_aug * 1e3:8.1f} ms")
    print(f"one BPTT iteration (stand-in), batch {B}, N_p {n_p}:    {seconds_bptt * 1e3:8.1f} ms")
    print(f"ratio: {seconds_aug / seconds_bptt:.3f}")


if __name__ == "__main__":
    main()
