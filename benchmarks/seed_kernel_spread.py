"""How far the seed study's stored runs move on another CPU kernel path (prints figures).

    ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE python benchmarks/seed_kernel_spread.py \
        [--arms augmented non_augmented_np250 ...] [--seeds 0 1 2] [--also build/unshipped] [--out FILE]

`figures/seeds.json` stores every run of every seed-study policy as the machine that evaluated it computed it. Run
under another kernel path (torch's portable kernels and MKL's reproducible branch emulate another CPU, as
`benchmarks/cross_kernel.py` does for the main job), this re-evaluates the named arms' policies on Table I's pairs
and compares each with its stored runs: the largest relative difference of one run's position error, and of each
kind of number of the study's statistics over the seeds that ran (`seeds.statistics`: a seed's step-weighted
average per speed, the seed mean, its sd and interval; for each comparison whose two arms both ran, its ratio and
interval). A closed loop whose rounding grows (a chaotic one) shows here as a difference far above
`evaluation.CROSS_KERNEL_SPREAD_MM`; the figures are what a test tolerance for such runs is derived from.

--also: folders where a checkpoint the checkout does not ship may lie (by its file name); a policy found nowhere is
skipped and named. --out merges the figures into that JSON file (figures/seed_kernel_spread.json holds the
measurement `seeds.RUN_SPREAD` and `seeds.CHAOTIC_SPREAD` are read from, tested). It asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from tdcr_lite.atomic import read_json, write_json
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import EVAL_SEED
from tdcr_lite.paper import artefacts
from studies import seeds
from tdcr_lite.paper.training import shipped_surrogate
from tdcr_lite.policy import load_policy
from tdcr_lite.runtime import configure_threads


def locate(path: str, also: list) -> Path | None:
    """The checkpoint at its registry path, else a file of the same name in one of `also`, else None."""
    for candidate in (artefacts.path(path), *(Path(d) / Path(path).name for d in also)):
        if candidate.exists():
            return candidate
    return None


def relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


KINDS = ("per_seed", "mean", "sd", "interval", "point")  # the numbers of `seeds.arm_statistics` / ratios


def spread(live, stored, kind=None) -> dict:
    """{kind: largest relative difference} over two statistics trees of the same shape (KINDS: the innermost
    named kind a number sits under)."""
    out = {}
    if isinstance(live, dict):
        for k in live:
            for kk, v in spread(live[k], stored[k], k if k in KINDS else kind).items():
                out[kk] = max(out.get(kk, 0.0), v)
    elif isinstance(live, list):
        for a, b in zip(live, stored):
            for kk, v in spread(a, b, kind).items():
                out[kk] = max(out.get(kk, 0.0), v)
    elif isinstance(live, float) and kind is not None and stored != 0:
        out[kind] = relative(live, stored)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="+", default=["augmented", "non_augmented"], choices=list(seeds.ARMS))
    ap.add_argument("--seeds", type=int, nargs="+", help="default: every seed of each arm")
    ap.add_argument("--also", nargs="*", default=["build/unshipped"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, help="write the figures as JSON")
    args = ap.parse_args(argv)
    configure_threads(args.threads)
    stored = seeds.stored_runs()
    specs = seeds.checkpoints()
    refs = seeds.references(["letters"])["letters"][0]
    models = {}
    kernels = {k: os.environ.get(k, "") for k in ("ATEN_CPU_CAPABILITY", "MKL_CBWR")}
    print(f"kernel path: {kernels}")
    out = {"kernels": kernels, "arms": {}, "ratios": {}, "skipped": []}
    live, stored_runs = {}, {}
    for arm in args.arms:
        live[arm], stored_runs[arm] = {}, {}
        for seed in args.seeds if args.seeds is not None else seeds.ARMS[arm].seeds:
            name = f"{arm} seed {seed}"
            path = locate(specs[arm, seed][0], args.also)
            if path is None or name not in stored or "letters" not in stored[name]["runs"]:
                out["skipped"].append(name)
                continue
            if load_policy(path)[1]["sha256"] != stored[name]["sha256"]:
                out["skipped"].append(f"{name} (other weights than stored)")
                continue
            t0 = time.perf_counter()
            kind = specs[arm, seed][3]  # the surrogate it trained through is its state estimator
            models.setdefault(kind, shipped_surrogate(kind))
            live[arm][seed] = seeds.run_dicts(load_controller(path, models[kind]), refs, EVAL_SEED)
            stored_runs[arm][seed] = stored[name]["runs"]["letters"]
            print(f"  {name}: {time.perf_counter() - t0:.0f} s", flush=True)
        if not live[arm]:
            del live[arm], stored_runs[arm]
    # every number of the study's statistics over the seeds that ran, live against stored, by kind
    stats_live, stats_stored = seeds.statistics(live), seeds.statistics(stored_runs)
    for arm in live:
        runs = [relative(a["position_mm"], b["position_mm"]) for s in live[arm]
                for a, b in zip(live[arm][s], stored_runs[arm][s])]
        out["arms"][arm] = {"seeds": sorted(live[arm]), "run_max_relative": max(runs),
                            "run_median_relative": sorted(runs)[len(runs) // 2],
                            **spread(stats_live["arms"][arm], stats_stored["arms"][arm])}
    for ratio in stats_live["ratios"]:
        out["ratios"][ratio] = spread(stats_live["ratios"][ratio], stats_stored["ratios"][ratio])
    for arm, s in out["arms"].items():
        print(f"{arm:30s} {len(s['seeds'])} seeds; largest relative difference: one run {s['run_max_relative']:.1e} "
              f"(median {s['run_median_relative']:.1e}), " + ", ".join(f"{k} {v:.1e}" for k, v in s.items()
                                                                       if k in KINDS))
    for ratio, r in out["ratios"].items():
        print(f"{ratio:42s} " + ", ".join(f"{k} {v:.1e}" for k, v in r.items()))
    if out["skipped"]:
        print("skipped: " + ", ".join(out["skipped"]))
    if args.out:  # merged into what the file holds: one measurement of several arms over several runs
        old = read_json(args.out) if args.out.is_file() else {}
        if old and old.get("kernels") != kernels:
            raise SystemExit(f"{args.out}: measured on the kernel path {old.get('kernels')}, this run on {kernels}")
        merged = {"command": "python benchmarks/seed_kernel_spread.py", "kernels": kernels,
                  "arms": {**old.get("arms", {}), **out["arms"]}, "ratios": {**old.get("ratios", {}), **out["ratios"]},
                  "runs": sorted({*old.get("runs", []), " ".join(["--arms", *args.arms] + (
                      ["--seeds", *map(str, args.seeds)] if args.seeds is not None else []))})}
        write_json(args.out, merged)


if __name__ == "__main__":
    main()
