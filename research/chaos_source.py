"""Which discontinuity of the robot makes the N_p = 250 closed loops chaotic? (prints figures)

    python research/chaos_source.py [--arm augmented_np250] [--seed 0] [--letters R O B T line] [--speeds 23 38 58]

One seed-study policy runs Table I's pairs on four robots: the shipped one, one without stick-slip friction, one
without the encoders' quantisation of the motor lengths, and one without either. Each robot runs twice, in two
processes, once on torch's native kernels and once on its portable ones with MKL's reproducible mode (what another
CPU does, `benchmarks/seed_kernel_spread.py`). It prints, per robot, the largest and the median relative
difference of a run's position error between the two, and the mean error. A robot on which the difference falls to
float64 rounding is one without the discontinuity that turns rounding into a finite difference. It asserts nothing.

    python research/chaos_source.py --trace B 23

traces one run instead (the pair given), on the shipped robot and on the one without encoder steps: step by step, the largest difference between the two kernel paths' measured
tip positions (mm) and the first step at which an encoder reading differs. A difference that grows steadily before
any reading differs is an unstable closed loop, not a rounding tie that one reading flips.

`--settle S --steps N` shorten every run (hold S seconds, track the first N steps): a smoke run of the same code.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import run_recorded

ROBOTS = {  # name -> RobotParams fields changed from the shipped robot
    "shipped": {},
    "no_stick_slip": {"static_friction_rad": 0.0, "kinetic_friction_rad": 0.0},
    "no_encoder_steps": {"encoder_resolution_mm": 0.0},
    "neither": {"static_friction_rad": 0.0, "kinetic_friction_rad": 0.0, "encoder_resolution_mm": 0.0},
}
READING_DIFFERS_MM = 1e-6  # a motor reading that differs by more: an encoder step (0.005 mm) flipped
PORTABLE = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}


class Recorder:
    """A controller that passes every call on and keeps the first robot's observation of each step (24,)."""

    def __init__(self, controller):
        self.controller, self.observations = controller, []

    def reset(self):
        self.controller.reset()

    def keep_first(self, n: int):
        self.controller.keep_first(n)

    def act(self, obs, reference, t):
        self.observations.append(obs[0].tolist())
        return self.controller.act(obs, reference, t)


def worker(args) -> None:
    """Run the policy in this process and write to args.worker, per robot: [position error per run, mm] on every
    robot, or with --trace every step's observation (steps, 24) of the one pair on the shipped robot and the one
    without encoder steps."""
    from tdcr_lite import trajectories
    from tdcr_lite.deployment import load_controller
    from tdcr_lite.evaluation import EVAL_SEED, HOLD_S, track_many
    from tdcr_lite.paper import artefacts
    from studies import seeds
    from tdcr_lite.paper.training import shipped_surrogate
    from tdcr_lite.robot import RobotParams
    from tdcr_lite.runtime import configure_threads

    configure_threads(1)
    path = artefacts.path(seeds.checkpoints()[args.arm, args.seed][0])
    model = shipped_surrogate()

    def letter(name, speed_mm_s):  # the robots differ in friction and encoders, not in geometry: one IK serves all
        ref = trajectories.letter(name, speed_mm_s)
        return replace(ref, poses=ref.poses[:args.steps], config=ref.config[:args.steps])

    settle_s = HOLD_S if args.settle is None else args.settle

    def run(controller, refs, params):
        return track_many(controller, refs, params, seed=EVAL_SEED, settle_s=settle_s)

    out = {}
    for name in ("shipped", "no_encoder_steps") if args.trace else ROBOTS:
        params = replace(RobotParams(), **ROBOTS[name])
        if args.trace:
            recorder = Recorder(load_controller(path, model))
            run(recorder, [letter(args.trace[0], float(args.trace[1]))], params)
            out[name] = recorder.observations
        else:
            refs = [letter(n, v) for v in args.speeds for n in args.letters]
            out[name] = [r.position_mm for r in run(load_controller(path, model), refs, params)]
    Path(args.worker).write_text(json.dumps(out))


def print_trace(args, results: dict) -> None:
    import numpy as np

    from tdcr_lite.robot import POSE_SLICE, RobotParams

    dt = RobotParams().dt_s

    print(f"{args.arm} seed {args.seed}, {args.trace[0]} at {args.trace[1]} mm/s, native against portable kernels: "
          "largest difference of the measured tip position (mm) at step ...")
    for name in ("shipped", "no_encoder_steps"):
        a, b = (np.asarray(results[k][name]) for k in ("native", "portable"))
        tip = np.abs(a[:, POSE_SLICE][:, :3] - b[:, POSE_SLICE][:, :3]).max(1)
        flips = np.nonzero((np.abs(a[:, :9] - b[:, :9]) > READING_DIFFERS_MM).any(1))[0]
        marks = [t for t in (100, 200, 300, 400, 500, 600, 800, 1000) if t < len(tip)] or [len(tip) - 1]
        line = ", ".join(f"{t}: {tip[t]:.0e}" for t in marks)
        if len(flips):
            grown = np.nonzero(tip[:flips[0]] > 1e-12)[0]  # the growth before any reading differs
            line += f"; first motor reading that differs (> {READING_DIFFERS_MM:g} mm) at step {flips[0]}"
            if len(grown) and flips[0] - grown[0] > 10:
                t0, t1 = grown[0], flips[0] - 1
                tau = (t1 - t0) * dt / np.log(tip[t1] / tip[t0])
                line += f", before it the difference grew {tip[t1] / tip[t0]:.0e}-fold in {(t1 - t0) * dt:.1f} s " \
                        f"(e-folding {tau:.2f} s)"
        else:
            line += f"; no motor reading differs by more than {READING_DIFFERS_MM:g} mm"
        print(f"  {name:18s} {line} (of {len(tip)} steps)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="augmented_np250", help="a seed-study arm (`seeds.ARMS`) trained through the GRU")
    ap.add_argument("--seed", type=int, default=0, help="its training seed (a checkpoint the checkout ships)")
    ap.add_argument("--letters", nargs="+", default=["R", "O", "B", "T", "line"])
    ap.add_argument("--speeds", type=float, nargs="+", default=[23.0, 38.0, 58.0])
    ap.add_argument("--trace", nargs=2, metavar=("LETTER", "SPEED"), help="trace one pair step by step")
    ap.add_argument("--settle", type=float, default=None, help="seconds each run holds its first pose (default "
                    "Table I's)")
    ap.add_argument("--steps", type=int, default=None, help="track each reference's first N steps (default all)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)  # run in this process, write the errors there
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    forwarded = ["--arm", args.arm, "--seed", str(args.seed), "--letters", *args.letters,
                 "--speeds", *map(str, args.speeds), *(["--trace", *args.trace] if args.trace else []),
                 *(["--settle", str(args.settle)] if args.settle is not None else []),
                 *(["--steps", str(args.steps)] if args.steps else [])]
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        procs = {path: subprocess.Popen([sys.executable, __file__, *forwarded, "--worker", f"{tmp}/{path}.json"],
                                        env={**os.environ, **env, "OMP_NUM_THREADS": "1"})
                 for path, env in (("native", {}), ("portable", PORTABLE))}  # two at a time
        for path, proc in procs.items():
            if proc.wait() != 0:
                raise SystemExit(f"the {path} run failed (exit {proc.returncode})")
            results[path] = json.loads(Path(f"{tmp}/{path}.json").read_text())
    if args.trace:
        return print_trace(args, results)
    print(f"{args.arm} seed {args.seed}, {len(args.letters) * len(args.speeds)} runs, native against portable kernels:")
    for name in ROBOTS:
        a, b = results["native"][name], results["portable"][name]
        diff = sorted(abs(x - y) / x for x, y in zip(a, b))
        print(f"  {name:18s} largest {diff[-1]:.1e}, median {diff[len(diff) // 2]:.1e} (relative); "
              f"mean error {sum(a) / len(a):.2f} mm")


if __name__ == "__main__":
    main() if "--worker" in sys.argv else run_recorded(main, __file__)  # a worker's output is its JSON
