"""Tuning that is fair to every arm: alpha chosen per arm as the mean over training seeds, at the paper's N_p.

`tuning.py` chose alpha from one training seed per candidate, at N_p = 100, on the figure eight; the shipped
configuration's figure-eight error spans 6.55-20.38 mm over ten seeds (`figures/seeds.json`'s arms,
`research/amortisation.py`), so a one-seed choice is mostly that seed's draw, and Dataset Ref's curve was not
monotone. This study chooses alpha again, for the augmented policy and for Dataset Ref alike.

Chosen before any of its policies was trained or evaluated, and not changed after:
- N_p = 250 steps (`HORIZON_STEPS`), the paper's: at the shipped alpha it beat the shipped N_p = 100 on the
  figure eight over seeds (`research/amortisation.py`'s rule), so it is where the shipped configuration goes.
- ARMS: the augmented policy and Dataset Ref (every other field as shipped). The other unperturbed arms take
  Dataset Ref's alpha and the position-only policy the augmented one's, as the shipped configuration does.
- GRID per arm: the shipped value and one step of the tuning grid either side of it (`tuning.ACTION_WEIGHTS`,
  about a factor 3; for Dataset Ref, whose value is the grid's smallest above 0, a third of it: 0.0001235).
- SEEDS: 0, 1, 2 for every candidate (seed 0 at the shipped alpha is the seed study's N_p = 250 checkpoint).
- The criterion: the mean over SEEDS of the step-weighted position error on the tuning set at the three speeds,
  on the robot with Table I's protocol; the lowest wins. If a grid edge wins, the value EDGE_FACTOR beyond it is
  trained and measured as well (EDGE_EXTENSIONS; ALPHAS is the grid with them), and the rule applied again.

Measured beside them once the choice was made, by the same criterion and seeds: the N_p = 100 configuration each arm
has (`config.short_horizon`, the shipped one), so that the record shows what N_p = 250 changes on the tuning set.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import trajectories, tuning_paths
from ..atomic import atomic_write, read_json, write_json
from ..deployment import load_controller
from ..evaluation import stored_repeats, summarise, track_many
from ..policy import load_policy
from . import config, registry
from .training import entry, shipped_surrogate, trained

HORIZON_STEPS = 250  # N_p, steps: the paper's
SEEDS = (0, 1, 2)
GRID = {  # arm (a config.SHIPPED name) -> alpha candidates of eq. (9), 1/(mm/s)^2, chosen before any was trained
    "augmented": (0.0003704, 0.001111, 0.003704),
    "non_augmented": (0.0001235, 0.0003704, 0.001111),
}
EDGE_FACTOR = 3.0
EDGE_EXTENSIONS = {"augmented": (0.0001235,), "non_augmented": (0.00004115,)}  # what the edge rule added, EDGE_FACTOR beyond
#   the edge that won (`choose`'s at_edge; figures/seed_tuning.md)
ALPHAS = {arm: tuple(sorted(GRID[arm] + EDGE_EXTENSIONS[arm])) for arm in GRID}
REPORT = "seed_tuning"  # figures/seed_tuning.{json,md}
PARTIAL = "seed_tuning.partial.json"


def checkpoints(arms=None, tuning_dir=config.TUNING_DIR) -> dict:
    """{(arm, alpha, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every candidate (of
    `arms`, default all), named by `registry.checkpoint`: one that the seed study or a sweep ships is that
    checkpoint, the others train into tuning_dir."""
    out = {}
    for arm in arms or ALPHAS:
        _, pcfg, tcfg, kind = entry(arm)
        for alpha in ALPHAS[arm]:
            for seed in SEEDS:
                cfg = replace(tcfg, action_weight=alpha, horizon_steps=HORIZON_STEPS, seed=seed)
                out[arm, alpha, seed] = registry.entry(pcfg, cfg, kind, tuning_dir)
    return out


def reference_checkpoints() -> dict:
    """{(arm, seed): (checkpoint, ...)} of each arm's N_p = 100 configuration (`config.short_horizon`) over SEEDS: the
    seed study's N_p = 100 arms."""
    out = {}
    for arm in ALPHAS:
        _, pcfg, tcfg, kind = entry(arm)
        for seed in SEEDS:
            out[arm, seed] = registry.entry(pcfg, replace(config.short_horizon(tcfg), seed=seed), kind)
    return out


def reference_name(arm: str, seed: int) -> str:
    short = config.short_horizon(entry(arm)[2])
    return f"{arm} N_p {short.horizon_steps} {short.action_weight:g} {seed}"


def training_graph(data_path=None, arms=None, tuning_dir=config.TUNING_DIR) -> dict:
    """The task graph (`retrain.training_graph`) of the candidates not trained yet: one stack of SEEDS per (arm,
    alpha), through the shipped surrogate as it is."""
    from .retrain import training_graph as graph
    from .training import SURROGATES

    todo = {f"{arm} alpha {alpha:g} seed {seed}": spec for (arm, alpha, seed), spec in checkpoints(arms, tuning_dir).items()
            if not trained(spec[0], spec[2], spec[1])}
    return graph(data_path, policies=todo, stack=True, trained_surrogates=SURROGATES)


def train(data_path=None, arms=None, client=None, log=print) -> dict:
    """Train (or resume) the candidates not trained yet: `training_graph`, here one task after another (client
    None) or on a Dask distributed client."""
    from .retrain import run

    return run(training_graph(data_path, arms), client, log=log)


def tuning_references() -> list:
    """The tuning set at the three speeds (speeds outer): 9 references."""
    return [r for v in trajectories.SPEEDS_MM_S for r in tuning_paths.references(v)]


def evaluate(done: dict | None = None, on_policy=None, log=print, trained_only: bool = False) -> dict:
    """Every candidate on the tuning set at the three speeds, on the robot with Table I's protocol: {"arm alpha
    seed": {"sha256": its checkpoint's weight digest, "runs": [{trajectory, speed_mm_s, steps, position_mm,
    orientation_deg}]}}. done: such a map from an earlier run, kept where the digest is unchanged.
    FileNotFoundError, before anything runs, naming the candidates not trained yet (trained_only: evaluate the
    trained ones and leave the others out, while a training still runs)."""
    specs = {f"{arm} {alpha:g} {seed}": spec for (arm, alpha, seed), spec in checkpoints().items()}
    specs |= {reference_name(arm, seed): spec for (arm, seed), spec in reference_checkpoints().items()}
    missing = [str(path) for path, pcfg, tcfg, _ in specs.values() if not trained(path, tcfg, pcfg)]
    if missing and not trained_only:
        raise FileNotFoundError(f"{', '.join(missing)}: not trained yet (tdcr-lite seed-tuning --train)")
    specs = {k: v for k, v in specs.items() if str(v[0]) not in missing}
    refs, model, out = tuning_references(), shipped_surrogate(), {}
    for name, (path, *_) in specs.items():
        digest = load_policy(config.path(path))[1]["sha256"]
        if (done or {}).get(name, {}).get("sha256") == digest:
            out[name] = done[name]
            continue
        runs = track_many(load_controller(config.path(path), model), refs)
        out[name] = {"sha256": digest, "runs": [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps,
                                                 "position_mm": r.position_mm, "orientation_deg": r.orientation_deg}
                                                for r in runs]}
        log(f"  {name}: {_weighted(out[name]['runs']):.2f} mm")
        if on_policy is not None:
            on_policy(out)
    if on_policy is not None:
        on_policy(out)  # the kept runs after the last new one too
    return out


def _weighted(runs: list, speed=None) -> float:
    """Step-weighted position error (mm) over the runs (of one speed, if given)."""
    rs = [r for r in runs if speed is None or r["speed_mm_s"] == speed]
    return float(np.average([r["position_mm"] for r in rs], weights=[r["steps"] for r in rs]))


def _over_seeds(runs_per_seed: list) -> dict:
    """{"per_seed": [mm], "mean": mm, "per_speed": {speed: seed-mean mm}} of one configuration's seeds' runs."""
    return {"per_seed": [_weighted(r) for r in runs_per_seed],
            "mean": float(np.mean([_weighted(r) for r in runs_per_seed])),
            "per_speed": {str(v): float(np.mean([_weighted(r, v) for r in runs_per_seed]))
                          for v in trajectories.SPEEDS_MM_S}}


def choose(evaluated: dict, alphas_by_arm=None) -> dict:
    """Per arm: {"candidates": {alpha: {"per_seed": [mm], "mean": mm, "per_speed": {speed: seed-mean mm}}},
    "chosen": the alpha with the lowest seed mean, "at_edge": whether that is a grid edge (the rule then asks for
    the next value beyond it)}. alphas_by_arm: the candidates {arm: alphas} (default ALPHAS)."""
    out = {}
    for arm, alphas in (alphas_by_arm or ALPHAS).items():
        cands = {}
        for alpha in alphas:
            cands[f"{alpha:g}"] = _over_seeds([evaluated[f"{arm} {alpha:g} {seed}"]["runs"] for seed in SEEDS])
        chosen = min(cands, key=lambda a: cands[a]["mean"])
        out[arm] = {"candidates": cands, "chosen": float(chosen),
                    "at_edge": chosen in (f"{alphas[0]:g}", f"{alphas[-1]:g}")}
        if all(reference_name(arm, seed) in evaluated for seed in SEEDS):
            short = config.short_horizon(entry(arm)[2])
            out[arm]["reference"] = {"horizon_steps": short.horizon_steps, "alpha": short.action_weight,
                                     **_over_seeds([evaluated[reference_name(arm, seed)]["runs"] for seed in SEEDS])}
    return out


def markdown(report: dict) -> str:
    """The study's table from its stored report."""
    speeds = [str(float(v)) for v in trajectories.SPEEDS_MM_S]
    lines = ["# alpha over training seeds, at N_p = %d, on the tuning set (`tdcr-lite seed-tuning`)" % HORIZON_STEPS,
             "", f"Tuning set: {', '.join(report['tuning_set'])} at {' / '.join(s[:-2] for s in speeds)} mm/s, on the "
             f"robot. Seeds {', '.join(map(str, report['seeds']))}. Position error, mm, step-weighted; the seed mean "
             "decides.", "",
             "| arm | alpha | per seed | mean | " + " | ".join(f"{s[:-2]} mm/s" for s in speeds) + " |",
             "| --- | --- | --- | --- | " + " | ".join("---" for _ in speeds) + " |"]
    for arm, r in report["choice"].items():
        for alpha, c in sorted(r["candidates"].items(), key=lambda item: float(item[0])):  # JSON sorts them as text
            mark = "**" if float(alpha) == r["chosen"] else ""
            lines.append(f"| {arm} | {mark}{alpha}{mark} | " + ", ".join(f"{x:.2f}" for x in c["per_seed"])
                         + f" | {mark}{c['mean']:.2f}{mark} | " + " | ".join(f"{c['per_speed'][s]:.2f}" for s in speeds)
                         + " |")
    for arm, r in report["choice"].items():
        if "reference" in r:
            ref = r["reference"]
            lines.append(f"| {arm}, N_p = {ref['horizon_steps']} | {ref['alpha']:g} | "
                         + ", ".join(f"{x:.2f}" for x in ref["per_seed"]) + f" | {ref['mean']:.2f} | "
                         + " | ".join(f"{ref['per_speed'][s]:.2f}" for s in speeds) + " |")
    lines.append("")
    for arm, r in report["choice"].items():
        lines.append(f"- {arm}: alpha {r['chosen']:g}" + (" (a grid edge: the next value beyond it is to be "
                                                          "measured)" if r["at_edge"] else ""))
    return "\n".join(lines) + "\n"


def stage(out_dir=None, reuse: bool = False, log=print) -> dict:
    """Evaluate every candidate, choose per arm, write out_dir/seed_tuning.{json,md} (default figures/). Resumes from
    out_dir/seed_tuning.partial.json; reuse keeps each stored candidate's runs whose checkpoint is unchanged."""
    from .seeds import evaluated_so_far

    out = Path(out_dir or config.path(config.FIGURES))
    done = evaluated_so_far(out, f"{REPORT}.json", PARTIAL, reuse)
    evaluated = evaluate(done, on_policy=lambda so_far: write_json(out / PARTIAL, so_far), log=log)
    report = {"command": "tdcr-lite seed-tuning", "horizon_steps": HORIZON_STEPS, "seeds": list(SEEDS),
              "alphas": {arm: list(a) for arm, a in ALPHAS.items()}, "tuning_set": list(tuning_paths.TUNING_SET),
              "checkpoints": {f"{arm} {alpha:g} {seed}": str(spec[0])
                              for (arm, alpha, seed), spec in checkpoints().items()},
              "policies": evaluated, "choice": choose(evaluated)}
    write_json(out / f"{REPORT}.json", report, repeats=stored_repeats)
    with atomic_write(out / f"{REPORT}.md", "w") as f:
        f.write(markdown(read_json(out / f"{REPORT}.json")))
    (out / PARTIAL).unlink(missing_ok=True)
    return report

