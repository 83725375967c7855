"""How much of Table I is the training seed: the augmented policy and Dataset Ref over ten training seeds each.

Table I compares one trained policy per row, one draw of its training seed. This study trains the two
configurations the paper's headline compares (`config.SHIPPED`'s "augmented" and "non_augmented") with the
training seeds SEEDS (the initial weights, the window sampling and the augmentation draws; the data, the session
split and the surrogate stay), evaluates every policy on Table I's 15 trajectory-speed pairs on the robot, and
reports each arm's mean with a 95 % bootstrap interval over seeds, the ratio augmented / Dataset Ref with a
paired bootstrap interval, and the rate of failed holds.

Chosen before any result of the study was seen, and not changed after:
- SEEDS = 0..9 for both arms. Seed 0 is the shipped checkpoint and seed 1 the ablation's second seed (the same
  configurations); seeds 2-9 are trained here, as one stack per arm (`train_policy.train_seeds`).
- The test set is Table I's: R, O, B, T and the line at 23 / 38 / 58 mm/s, the same evaluation session and seed.
- A failed hold: the position error at the end of the 8 s hold on the first pose above HOLD_FAILURE_MM.
- Intervals: the percentile bootstrap, BOOTSTRAP_RESAMPLES resamples with seed BOOTSTRAP_SEED. A mean's interval
  resamples seeds; the ratio's resamples the seeds of each arm and, jointly for both arms, the 15 runs.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import trajectories
from ..atomic import atomic_write, read_json, write_json
from ..deployment import load_controller
from ..evaluation import stored_repeats, track_many
from . import config, registry
from .training import entry, shipped_surrogate, train_configs

SEEDS = tuple(range(10))
ARMS = ("augmented", "non_augmented")
HOLD_FAILURE_MM = 20.0  # mm from the first pose at the end of the hold
BOOTSTRAP_RESAMPLES = 10000
BOOTSTRAP_SEED = 0
INTERVAL = (2.5, 97.5)  # percentiles: a 95 % interval


def checkpoints() -> dict:
    """{(arm, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every policy of the study,
    named by `registry.checkpoint` (seed 0 is the shipped checkpoint, seed 1 the ablation's)."""
    out = {}
    for arm in ARMS:
        _, pcfg, tcfg, kind = entry(arm)
        for seed in SEEDS:
            out[arm, seed] = registry.entry(pcfg, replace(tcfg, seed=seed), kind)
    return out


def train(data_path=None, log=print) -> dict:
    """Train (or resume) the study's policies that are not shipped under a name of their own, one stack of seeds
    per arm; {name: history}."""
    named = set(registry.aliases().values())
    todo = {f"{arm} seed {seed}": spec for (arm, seed), spec in checkpoints().items() if spec[0] not in named}
    return train_configs(todo, data_path, progress=False, log=log, stack=True)


def evaluate(log=print) -> dict:
    """Every policy of the study on Table I's 15 pairs on the robot: {arm: {seed: [run dict]}} with each run's
    trajectory, speed, steps, position and orientation error and reaching error at the end of the hold."""
    model, references = shipped_surrogate(), trajectories.test_references()
    out = {arm: {} for arm in ARMS}
    for (arm, seed), (path, *_) in checkpoints().items():
        t0 = time.perf_counter()
        runs = track_many(load_controller(config.path(path), model), references)
        out[arm][seed] = [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps,
                           "position_mm": r.position_mm, "orientation_deg": r.orientation_deg,
                           "reach_position_mm": r.reach_position_mm} for r in runs]
        log(f"  {arm:14s} seed {seed}: {weighted(out[arm][seed]):6.2f} mm ({time.perf_counter() - t0:.0f} s)")
    return out


def weighted(runs: list, field: str = "position_mm", keep=None) -> float:
    """Step-weighted mean of a field over runs (Table I's average); keep: indices of the runs to use (repeats
    allowed, a bootstrap resample)."""
    index = range(len(runs)) if keep is None else keep
    return float(np.average([runs[i][field] for i in index], weights=[runs[i]["steps"] for i in index]))


def _groups(runs: list) -> dict:
    """{'23.0', '38.0', '58.0', 'average': indices of the runs in it}."""
    out = {str(s): [i for i, r in enumerate(runs) if r["speed_mm_s"] == s] for s in trajectories.SPEEDS_MM_S}
    out["average"] = list(range(len(runs)))
    return out


def statistics(evaluated: dict) -> dict:
    """Per arm and speed (and the average): each seed's error, the mean over seeds with its 95 % bootstrap
    interval; the failed holds; the ratio augmented / Dataset Ref of the seed means with its paired interval."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    seeds = {arm: sorted(evaluated[arm]) for arm in ARMS}
    groups = _groups(evaluated[ARMS[0]][seeds[ARMS[0]][0]])
    arms = {}
    for arm in ARMS:
        per_seed = {key: np.array([weighted(evaluated[arm][s], keep=idx) for s in seeds[arm]])
                    for key, idx in groups.items()}
        draws = rng.integers(0, len(seeds[arm]), (BOOTSTRAP_RESAMPLES, len(seeds[arm])))
        reach = np.array([[r["reach_position_mm"] for r in evaluated[arm][s]] for s in seeds[arm]])
        arms[arm] = {
            "seeds": seeds[arm],
            "position_mm": {key: {"per_seed": v.tolist(), "mean": float(v.mean()), "sd": float(v.std(ddof=1)),
                                  "interval": np.percentile(v[draws].mean(1), INTERVAL).tolist()}
                            for key, v in per_seed.items()},
            "failed_holds": int((reach > HOLD_FAILURE_MM).sum()), "runs": int(reach.size),
            "seeds_with_a_failed_hold": int((reach > HOLD_FAILURE_MM).any(1).sum()),
        }
    ratio = {}
    errors = {arm: np.array([[r["position_mm"] for r in evaluated[arm][s]] for s in seeds[arm]]) for arm in ARMS}
    steps = np.array([r["steps"] for r in evaluated[ARMS[0]][seeds[ARMS[0]][0]]], dtype=float)
    for key, idx in groups.items():
        idx = np.asarray(idx)
        point = arms[ARMS[0]]["position_mm"][key]["mean"] / arms[ARMS[1]]["position_mm"][key]["mean"]
        runs = idx[rng.integers(0, len(idx), (BOOTSTRAP_RESAMPLES, len(idx)))]  # the same runs for both arms
        w = steps[runs]  # (R, m)
        means = []
        for arm in ARMS:
            per_seed = (errors[arm][:, runs] * w).sum(-1) / w.sum(-1)  # (S, R): each seed on the resampled runs
            pick = rng.integers(0, len(seeds[arm]), (BOOTSTRAP_RESAMPLES, len(seeds[arm])))  # resampled seeds
            means.append(np.take_along_axis(per_seed.T, pick, 1).mean(1))
        ratio[key] = {"point": point, "interval": np.percentile(means[0] / means[1], INTERVAL).tolist()}
    return {"arms": arms, "ratio_augmented_over_dataset_ref": ratio, "hold_failure_mm": HOLD_FAILURE_MM,
            "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                          "interval_percentiles": list(INTERVAL)}}


LABELS = {"augmented": "Ours (w/ augmentation)", "non_augmented": "Dataset ref (w/o aug.)"}


def markdown(report: dict) -> str:
    """The study as tables: each arm's mean [95 % interval] per speed, per seed, and the ratio."""
    stats = report["statistics"]
    keys = [str(s) for s in trajectories.SPEEDS_MM_S] + ["average"]
    lines = [f"Position error (mm) on Table I's 15 pairs, mean over {len(SEEDS)} training seeds [95 % bootstrap "
             "interval]:", "", "| | " + " | ".join(f"{k} mm/s" if k != "average" else "average" for k in keys)
             + " | failed holds |", "| --- |" + " --- |" * (len(keys) + 1)]
    for arm, s in stats["arms"].items():
        cells = " | ".join(f"{s['position_mm'][k]['mean']:.2f} [{s['position_mm'][k]['interval'][0]:.2f}, "
                           f"{s['position_mm'][k]['interval'][1]:.2f}]" for k in keys)
        lines.append(f"| {LABELS[arm]} | {cells} | {s['failed_holds']} of {s['runs']} runs "
                     f"({s['seeds_with_a_failed_hold']} of {len(s['seeds'])} seeds) |")
    r = stats["ratio_augmented_over_dataset_ref"]
    lines.append("| augmented / Dataset ref | " + " | ".join(
        f"{r[k]['point']:.2f} [{r[k]['interval'][0]:.2f}, {r[k]['interval'][1]:.2f}]" for k in keys) + " | |")
    lines += ["", f"A failed hold: more than {stats['hold_failure_mm']:g} mm from the first pose at the end of the "
              "8 s hold. Each seed's step-weighted average (mm):", "",
              "| seed | " + " | ".join(LABELS[a] for a in stats["arms"]) + " |", "| --- |" + " --- |" * len(ARMS)]
    for i, seed in enumerate(stats["arms"][ARMS[0]]["seeds"]):
        lines.append(f"| {seed} | " + " | ".join(f"{stats['arms'][a]['position_mm']['average']['per_seed'][i]:.2f}"
                                                 for a in ARMS) + " |")
    return "\n".join(lines) + "\n"


def stage(out_dir=None, log=print) -> dict:
    """Evaluate every policy of the study (they must be trained: `tdcr-lite seeds --train`); write
    figures/seeds.{json,md}."""
    missing = [str(p) for p, *_ in checkpoints().values() if not config.path(p).exists()]
    if missing:
        raise FileNotFoundError(f"{', '.join(missing)}: not trained yet (tdcr-lite seeds --train)")
    out = Path(out_dir or config.path(config.FIGURES))
    evaluated = evaluate(log=log)
    report = {"command": "tdcr-lite seeds", "seeds": list(SEEDS), "arms": list(ARMS),
              "checkpoints": {f"{arm} seed {seed}": str(spec[0]) for (arm, seed), spec in checkpoints().items()},
              "runs": {arm: {str(s): runs for s, runs in v.items()} for arm, v in evaluated.items()},
              "statistics": statistics(evaluated)}
    write_json(out / "seeds.json", report, repeats=stored_repeats)
    with atomic_write(out / "seeds.md", "w") as f:
        f.write("# Training seeds: the augmented policy and Dataset Ref (`tdcr-lite seeds`)\n\n"
                + markdown(read_json(out / "seeds.json")))
    return report
