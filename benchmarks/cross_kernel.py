"""How far the main job's numbers and a training run move between CPU kernel paths (prints figures).

    python benchmarks/cross_kernel.py [--paths native default default+cbwr] [--training-iterations 100]
                                      [--skip-main-job] [--out build/cross_kernel]

Another CPU rounds differently: torch picks its kernels by the processor's capability (AVX-512, AVX2, or the
portable `default`), and MKL its matrix products by processor and vendor. This emulates other CPUs on one
machine: `native` as it comes, `default` with ATEN_CPU_CAPABILITY=default (torch's portable kernels),
`default+cbwr` with MKL's conditional numerical reproducibility mode (MKL_CBWR=COMPATIBLE, the branch MKL makes
reproducible across vendors) as well.

For each path, in its own process (two at a time), it runs the main job (`tdcr-lite reproduce`) into
<out>/<path>/ with every JSON float stored at full precision (17 significant digits instead of STORED_DIGITS),
then compares every number of every JSON file with the first path's: the largest absolute and relative
difference and where, the numbers that differ by more than 1e-6 relative (the runs that do not repeat), whether
the files are byte-identical once rounded to STORED_DIGITS, whether the main job would keep each stored file
(`atomic.write_json`'s repeat rule: `evaluation.stored_repeats`, `sweeps.stored_repeats` for the chaotic sweep
runs), and whether every PNG and Markdown file is byte-identical. With --training-iterations N it also trains the shipped augmented
configuration for N iterations under each path (float32, as training runs) and reports how far the objectives,
the weights and the trained policy's closed-loop error on the line at 58 mm/s (float64) move. The tolerances of
tests/ that compare live with stored numbers come from the figures this prints
(`evaluation.CROSS_KERNEL_SPREAD_MM`).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
APART_RELATIVE = 1e-6  # a number further apart than this between two paths does not repeat across CPUs
PATHS = {"native": {}, "default": {"ATEN_CPU_CAPABILITY": "default"},
         "default+cbwr": {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}}

MAIN_JOB = """
import sys
import tdcr_lite.atomic as atomic
atomic.STORED_DIGITS = 17  # full float64 precision, to measure the spread
from tdcr_lite.paper.reproduce import reproduce
from tdcr_lite.runtime import configure_threads
configure_threads(1)
# one process: a second one would import tdcr_lite afresh and store at STORED_DIGITS
reproduce(out_dir=sys.argv[1], run_record=sys.argv[1] + "/run_record.json", processes=1)
"""

TRAINING = """
import json, sys, dataclasses
import torch
from tdcr_lite import data, surrogate, trajectories
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import track
from tdcr_lite.paper import config
from tdcr_lite.runtime import configure_threads
from tdcr_lite.train_policy import train
configure_threads(1)
path = artefacts.CHECKPOINTS["augmented"]
pcfg, tcfg = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
tcfg = dataclasses.replace(tcfg, iterations=int(sys.argv[2]), val_every=int(sys.argv[2]))
model = surrogate.load(artefacts.path(artefacts.SURROGATE))[0]
out = sys.argv[1] + "/policy.pt"
policy, history = train(data.load(artefacts.path(artefacts.DATASET)), model, pcfg, tcfg, out, resume=False,
                        progress=False)
run = track(load_controller(out, model), trajectories.letter("line", 58.0))
weights = {k: v.double().flatten().tolist() for k, v in policy.state_dict().items()}
json.dump({"train_objective": history["train_objective"], "val_objective": history["val_objective"],
           "weights": weights, "line58_position_mm": run.position_mm}, open(sys.argv[1] + "/training.json", "w"))
"""


def run_all(script: str, names: list, out: Path, extra: list) -> None:
    """Run script once per kernel path, two processes at a time; fail loudly if one fails."""
    pending = list(names)
    while pending:
        batch, pending = pending[:2], pending[2:]
        procs = []
        for name in batch:
            (out / name).mkdir(parents=True, exist_ok=True)
            env = {k: v for k, v in os.environ.items() if k not in ("ATEN_CPU_CAPABILITY", "MKL_CBWR")}
            env.update({**PATHS[name], "TDCR_THREADS": "1"})
            procs.append((name, subprocess.Popen([sys.executable, "-c", script, str(out / name), *extra], env=env,
                                                 cwd=ROOT)))
        for name, p in procs:
            if p.wait() != 0:
                raise SystemExit(f"{name}: the run failed (exit {p.returncode})")


def leaves(x, where=""):
    """Every (path, value) leaf of a JSON document."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from leaves(v, f"{where}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from leaves(v, f"{where}[{i}]")
    else:
        yield where, x


def compare_numbers(a, b) -> dict:
    """The largest absolute and relative difference between two JSON documents of the same structure, where
    each occurs, and the leaves that differ in anything but a number."""
    worst_abs, worst_rel, other, apart = (0.0, ""), (0.0, ""), [], []
    la, lb = dict(leaves(a)), dict(leaves(b))
    for where in sorted(set(la) | set(lb)):
        x, y = la.get(where), lb.get(where)
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (x, y))
        if numbers and math.isfinite(x) and math.isfinite(y):
            d = abs(x - y)
            rel = d / max(abs(x), abs(y)) if d else 0.0
            worst_abs = max(worst_abs, (d, where))
            worst_rel = max(worst_rel, (rel, where))
            if rel > APART_RELATIVE:
                apart.append(where)
        elif not (x == y or (numbers and math.isnan(x) and math.isnan(y))):
            other.append(where)
    return {"abs": worst_abs, "rel": worst_rel, "other": other, "apart": apart}


def main_job(names: list, out: Path) -> None:
    from tdcr_lite.atomic import STORED_DIGITS, _repeats, rounded
    from tdcr_lite.evaluation import stored_repeats
    from tdcr_lite.paper import sweeps

    def kept(a, b, file_name) -> bool:  # what the main job's write does with b over a stored a (`write_json`)
        rule = sweeps.stored_repeats if file_name in ("sweeps.json", "results.json") else stored_repeats
        return _repeats(json.loads(json.dumps(rounded(a))), b, rule, ())

    run_all(MAIN_JOB, names, out, [])
    base = out / names[0]
    for name in names:
        record = json.loads((out / name / "run_record.json").read_text())
        print(f"dataset check on {name}: max |difference| {record.get('dataset_max_abs_difference')}, "
              f"{record.get('dataset_encoder_flip_rows')} rows with an encoder flip, in sessions "
              f"{record.get('dataset_flip_sessions')}")
    print(f"main job, every file against {names[0]}:")
    for name in names[1:]:
        worst_abs, worst_rel, rounding_flips, changed, apart, rewritten = (0.0, ""), (0.0, ""), [], [], [], []
        for f in sorted(base.iterdir()):
            g = out / name / f.name
            if f.name == "run_record.json":
                continue
            if f.suffix == ".json":
                a, b = json.loads(f.read_text()), json.loads(g.read_text())
                c = compare_numbers(a, b)
                worst_abs = max(worst_abs, (c["abs"][0], f"{f.name}{c['abs'][1]}"))
                worst_rel = max(worst_rel, (c["rel"][0], f"{f.name}{c['rel'][1]}"))
                changed += [f"{f.name}{w}" for w in c["other"]]
                apart += [f"{f.name}{w}" for w in c["apart"]]
                if json.dumps(rounded(a)) != json.dumps(rounded(b)):
                    rounding_flips.append(f.name)
                if not kept(a, b, f.name):
                    rewritten.append(f.name)
            elif f.read_bytes() != g.read_bytes():
                changed.append(f.name)
        print(f"  {name:13s} largest difference {worst_abs[0]:.3g} (at {worst_abs[1]}); largest relative "
              f"{worst_rel[0]:.3g} (at {worst_rel[1]})")
        groups = sorted({"/".join(w.split("/")[:3]).split("[")[0] for w in apart})
        print(f"  {'':13s} {len(apart)} numbers more than {APART_RELATIVE:g} relative apart, in: {', '.join(groups) or '-'}")
        print(f"  {'':13s} JSON at {STORED_DIGITS} significant digits: "
              f"{'byte-identical' if not rounding_flips else 'differs in ' + ', '.join(rounding_flips)}; "
              f"PNG, Markdown and non-numeric fields: {'identical' if not changed else 'differ: ' + ', '.join(changed)}")
        print(f"  {'':13s} over files stored from {names[0]}, the main job would keep "
              f"{'every JSON file' if not rewritten else 'all but ' + ', '.join(rewritten)} (their numbers repeat)")


def training(names: list, out: Path, iterations: int) -> None:
    run_all(TRAINING, names, out, [str(iterations)])
    runs = {n: json.loads((out / n / "training.json").read_text()) for n in names}
    base = runs[names[0]]
    print(f"training the shipped augmented configuration for {iterations} iterations, against {names[0]}:")
    for name in names[1:]:
        r = runs[name]
        obj = max(abs(x - y) / abs(x) for x, y in zip(base["train_objective"], r["train_objective"]))
        first10 = max(abs(x - y) / abs(x) for x, y in zip(base["train_objective"][:10], r["train_objective"][:10]))
        w = max(abs(x - y) for k in base["weights"] for x, y in zip(base["weights"][k], r["weights"][k]))
        print(f"  {name:13s} objectives: largest relative difference {obj:.3g} ({first10:.3g} over the first 10); "
              f"weights: largest |difference| {w:.3g}; line at 58 mm/s {r['line58_position_mm']:.6f} against "
              f"{base['line58_position_mm']:.6f} mm")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--paths", nargs="+", default=list(PATHS), choices=list(PATHS),
                   help="kernel paths, the first the base (default: all three)")
    p.add_argument("--training-iterations", type=int, default=0, help="also train for this many iterations (0: no)")
    p.add_argument("--skip-main-job", action="store_true", help="only the training comparison")
    p.add_argument("--out", type=Path, default=ROOT / "build" / "cross_kernel", help="working folder")
    args = p.parse_args(argv)
    if not args.skip_main_job:
        main_job(args.paths, args.out / "main_job")
    if args.training_iterations > 0:
        training(args.paths, args.out / "training", args.training_iterations)


if __name__ == "__main__":
    main()
