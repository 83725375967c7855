"""Which discontinuity of the robot makes the N_p = 250 closed loops chaotic? (prints figures)

    python research/chaos_source.py [--arm augmented_np250] [--seed 0] [--letters R O B T line] [--speeds 23 38 58]

One seed-study policy runs Table I's pairs on four robots: the shipped one, one without stick-slip friction, one
without the encoders' quantisation of the motor lengths, and one without either. Each robot runs twice, in two
processes, once on torch's native kernels and once on its portable ones with MKL's reproducible mode (what another
CPU does, `benchmarks/seed_kernel_spread.py`). It prints, per robot, the largest and the median relative
difference of a run's position error between the two, and the mean error. A robot on which the difference falls to
float64 rounding is one without the discontinuity that turns rounding into a finite difference. It asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROBOTS = {  # name -> RobotParams fields changed from the shipped robot
    "shipped": {},
    "no_stick_slip": {"static_friction_rad": 0.0, "kinetic_friction_rad": 0.0},
    "no_encoder_steps": {"encoder_resolution_mm": 0.0},
    "neither": {"static_friction_rad": 0.0, "kinetic_friction_rad": 0.0, "encoder_resolution_mm": 0.0},
}
PORTABLE = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}


def worker(args) -> None:
    """Run the policy on every robot in this process; write {robot: [position error per run, mm]} to args.worker."""
    from tdcr_lite import trajectories
    from tdcr_lite.deployment import load_controller
    from tdcr_lite.evaluation import EVAL_SEED, track_many
    from tdcr_lite.paper import config, seeds
    from tdcr_lite.paper.training import shipped_surrogate
    from tdcr_lite.robot import RobotParams
    from tdcr_lite.runtime import configure_threads

    configure_threads(1)
    path = config.path(seeds.checkpoints()[args.arm, args.seed][0])
    model = shipped_surrogate()
    out = {}
    for name, changes in ROBOTS.items():
        params = replace(RobotParams(), **changes)
        refs = [trajectories.letter(n, v, params) for v in args.speeds for n in args.letters]
        out[name] = [r.position_mm for r in track_many(load_controller(path, model), refs, params, seed=EVAL_SEED)]
    Path(args.worker).write_text(json.dumps(out))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="augmented_np250", help="a seed-study arm (`seeds.ARMS`) trained through the GRU")
    ap.add_argument("--seed", type=int, default=0, help="its training seed (a checkpoint the checkout ships)")
    ap.add_argument("--letters", nargs="+", default=["R", "O", "B", "T", "line"])
    ap.add_argument("--speeds", type=float, nargs="+", default=[23.0, 38.0, 58.0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)  # run in this process, write the errors there
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    forwarded = ["--arm", args.arm, "--seed", str(args.seed), "--letters", *args.letters,
                 "--speeds", *map(str, args.speeds)]
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        procs = {path: subprocess.Popen([sys.executable, __file__, *forwarded, "--worker", f"{tmp}/{path}.json"],
                                        env={**os.environ, **env, "OMP_NUM_THREADS": "1"})
                 for path, env in (("native", {}), ("portable", PORTABLE))}  # two at a time
        for path, proc in procs.items():
            if proc.wait() != 0:
                raise SystemExit(f"the {path} run failed (exit {proc.returncode})")
            results[path] = json.loads(Path(f"{tmp}/{path}.json").read_text())
    print(f"{args.arm} seed {args.seed}, {len(args.letters) * len(args.speeds)} runs, native against portable kernels:")
    for name in ROBOTS:
        a, b = results["native"][name], results["portable"][name]
        diff = sorted(abs(x - y) / x for x, y in zip(a, b))
        print(f"  {name:18s} largest {diff[-1]:.1e}, median {diff[len(diff) // 2]:.1e} (relative); "
              f"mean error {sum(a) / len(a):.2f} mm")


if __name__ == "__main__":
    main()
