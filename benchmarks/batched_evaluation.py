"""Sequential against batched closed-loop evaluation of one controller on Table I's 15 pairs (prints figures).

    python benchmarks/batched_evaluation.py [--controllers augmented jacobian_feedback] [--threads 1] [--copies 5]

For each controller: the batched run (`evaluation.track_many`, the 15 references as one batch of robot sessions)
first, then the same 15 runs one after another (`evaluation.track`, a batch of one each); wall time of both,
their ratio, the largest difference between the per-run position / orientation errors, and the process's peak
resident memory after the batched runs (torch itself included). Jacobian variants take the swept gain and damping
of figures/jacobian_sweep.json. Every controller runs in float64 (`runtime.for_evaluation`), so batched and
sequential runs agree to float64 rounding.

--copies K also times one batch of K copies of the 15 references against K x the batch of 15: the most that
running K controllers of one kind in one closed loop could save (they would share the robot's steps and the
Python loop, but each keeps its own arithmetic: a policy its 49-chain state estimator per robot).
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

from tdcr_lite import trajectories
from tdcr_lite.evaluation import track, track_many
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.config import SHIPPED
from tdcr_lite.paper.training import shipped_surrogate
from tdcr_lite.runtime import configure_threads
from tdcr_lite.deployment import load_controller


def controller(name: str, sweep_path: Path):
    """A shipped policy by name, or 'jacobian_<mode>' at the stored sweep's best gain and damping."""
    if name in SHIPPED:
        return load_controller(artefacts.CHECKPOINTS[name], shipped_surrogate())
    mode = name.removeprefix("jacobian_")
    best = json.loads(sweep_path.read_text())["best"][mode]
    return JacobianController(JacobianConfig(mode=mode, gain_per_s=best["gain_per_s"], damping=best["damping"]))


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MB (ru_maxrss is in kB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def compare(name: str, references: list, sweep_path: Path) -> dict:
    ctrl = controller(name, sweep_path)
    t0 = time.perf_counter()
    batched = track_many(ctrl, references)
    t_batched = time.perf_counter() - t0
    rss = peak_rss_mb()
    t0 = time.perf_counter()
    sequential = [track(ctrl, ref) for ref in references]
    t_sequential = time.perf_counter() - t0
    return {"controller": name, "runs": len(references), "sequential_s": t_sequential, "batched_s": t_batched,
            "speedup": t_sequential / t_batched, "peak_rss_mb_after_batched": rss,
            "max_position_difference_mm": max(abs(a.position_mm - b.position_mm) for a, b in zip(batched, sequential)),
            "max_orientation_difference_deg": max(abs(a.orientation_deg - b.orientation_deg)
                                                  for a, b in zip(batched, sequential))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controllers", nargs="+", default=["augmented", "jacobian_feedback"],
                   help="shipped policy names or jacobian_<mode> (default: augmented jacobian_feedback)")
    p.add_argument("--sweep", default="figures/jacobian_sweep.json", help="where the Jacobian's gain and damping are")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--copies", type=int, default=0, help="also time K copies of the references as one batch")
    args = p.parse_args(argv)
    configure_threads(args.threads)
    references = trajectories.test_references()
    print(f"{len(references)} references, {sum(len(r.poses) for r in references)} reference steps in all")
    for name in args.controllers:
        r = compare(name, references, Path(args.sweep))
        print(f"{name:20s} sequential {r['sequential_s']:6.1f} s, batched {r['batched_s']:5.1f} s, "
              f"ratio {r['speedup']:5.1f}x; largest difference {r['max_position_difference_mm']:.1e} mm, "
              f"{r['max_orientation_difference_deg']:.1e} deg; peak RSS {r['peak_rss_mb_after_batched']:.0f} MB")
        sys.stdout.flush()
        if args.copies > 1:
            ctrl = controller(name, Path(args.sweep))
            t0 = time.perf_counter()
            track_many(ctrl, references * args.copies)
            t_copies = time.perf_counter() - t0
            print(f"{name:20s} {args.copies} copies as one batch {t_copies:6.1f} s against {args.copies} x "
                  f"{r['batched_s']:.1f} s = {args.copies * r['batched_s']:.1f} s: "
                  f"{t_copies / (args.copies * r['batched_s']):.2f} of the time", flush=True)


if __name__ == "__main__":
    main()
