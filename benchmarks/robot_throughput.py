"""Robot-steps per second of the synthetic TDCR at batch 1 and batch 1024 (prints figures; asserts nothing).

    python benchmarks/robot_throughput.py [--threads 1] [--device cpu] [--repeats 5]

A robot-step is one robot advanced by one 20 ms period. Each figure is the best of several repeats, since a
shared machine only ever makes a run slower.
"""
from __future__ import annotations

import argparse
import platform
import time

import torch

from tdcr_lite.robot import RobotParams, SyntheticTDCR
from tdcr_lite.runtime import configure_threads


def measure(batch: int, steps: int, repeats: int, device: str) -> float:
    robot = SyntheticTDCR(RobotParams(), session_ids=range(batch), seed=0, device=device)
    g = torch.Generator().manual_seed(0)
    actions = (torch.randn(steps, batch, 9, generator=g, dtype=torch.float64) * 6.0).to(device)
    for a in actions[:20]:  # warm-up
        robot.step(a)
    best = float("inf")
    for _ in range(repeats):
        robot.reset()
        if device != "cpu":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for a in actions:
            robot.step(a)
        if device != "cpu":
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - t0)
    return batch * steps / best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    configure_threads(args.threads)
    print(f"torch {torch.__version__}, {platform.processor() or platform.machine()}, threads {args.threads}, device {args.device}")
    for batch, steps in ((1, 2000), (1024, 200)):
        rate = measure(batch, steps, args.repeats, args.device)
        print(f"batch {batch:5d}: {rate:12,.0f} robot-steps/s  ({1e6 * batch / rate:8.1f} us per step of the batch)")


if __name__ == "__main__":
    main()
