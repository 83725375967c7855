"""The ablation (beyond the paper): which ingredient of the method carries how much, on the 15 test pairs.

Each row is one policy, trained with the shipped budget and differing from the augmented policy in one thing: the
reference base (measured future poses or the commanded references of the data) x perturbations (on / off) with
the paper's inputs; Table I's two policies again with references relative to the pose; the augmented policy
without h_t; the augmented policy trained through the memoryless surrogate; and a second training seed of Table
I's two policies. Rows come from `config.SHIPPED` and `config.ABLATION`; every number is a closed-loop run on the
robot (`evaluation.track_many`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import trajectories
from ..atomic import atomic_write, read_json, save_figure, write_json
from ..evaluation import stored_repeats
from ..robot import RobotParams
from . import artefacts, config
from .table1 import evaluate
from .training import entry, shipped_controller, shipped_surrogate

# The rows, in reading order: name -> what it removes or changes against the augmented policy
ROWS = {
    "augmented": "nothing (the paper's method: measured poses, perturbed, the paper's inputs)",
    "measured_ref": "the perturbations",
    "non_augmented": "the perturbations, and the base becomes the commanded references (the paper's Dataset Ref)",
    **{name: spec.removes for name, spec in config.ABLATION.items() if name not in ("augmented_seed1", "non_augmented_seed1")},
    "augmented_relative": "the paper's inputs: references relative to the pose",
    "augmented_seed1": config.ABLATION["augmented_seed1"].removes,
    "non_augmented_seed1": config.ABLATION["non_augmented_seed1"].removes,
}
SEED_PAIRS = {"augmented": ("augmented", "augmented_seed1"), "non_augmented": ("non_augmented", "non_augmented_seed1")}


def describe(name: str) -> dict:
    """What a row's policy is trained with: base, perturbations, encoding, h_t, surrogate, seed."""
    _, pcfg, tcfg, kind = entry(name)
    return {"reference_base": tcfg.reference, "perturbations": tcfg.augment, "encoding": pcfg.reference_encoding,
            "uses_state": pcfg.use_state, "surrogate": kind, "seed": tcfg.seed, "removes": ROWS[name]}


def controllers(names=None) -> dict:
    names = list(ROWS) if names is None else list(names)
    model = shipped_surrogate()
    return {name: shipped_controller(name, model) for name in names}


def table(evaluated: dict) -> dict:
    """Rows with their description and summary; the seed spread of Table I's two policies and their ratio per
    seed pairing."""
    speeds = [str(s) for s in trajectories.SPEEDS_MM_S] + ["average"]
    rows = {name: {**describe(name), "summary": {str(k): v for k, v in e["summary"].items()},
                   "runs": [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "position_mm": r.position_mm,
                             "orientation_deg": r.orientation_deg} for r in e["results"]]}
            for name, e in evaluated.items()}
    seeds = {}
    for label, pair in SEED_PAIRS.items():
        if all(p in rows for p in pair):
            seeds[label] = {k: [rows[p]["summary"][k]["position_mm"] for p in pair] for k in speeds}
    ratios = {}
    if len(seeds) == 2:
        for k in speeds:
            ratios[k] = [a / b for a in seeds["augmented"][k] for b in seeds["non_augmented"][k]]
    return {"rows": rows, "speeds": speeds, "seeds_position_mm": seeds,
            "augmented_over_dataset_ref_all_seed_pairs": ratios}


def markdown(tab: dict) -> str:
    keys = tab["speeds"]
    head = " | ".join(f"{k} mm/s" if k != "average" else "average" for k in keys)
    trained = {(c.train.iterations, c.train.horizon_steps) for c in (*config.SHIPPED.values(), *config.ABLATION.values())}
    budget = ", ".join(f"{i} iterations, N_p = {n}" for i, n in sorted(trained))
    lines = [f"Position error (mm) on the robot, orientation (deg) on average; every policy {budget}; alpha "
             f"{config.SHIPPED_HORIZON.augmented_action_weight:g} for the perturbed references, {config.SHIPPED_HORIZON.unperturbed_action_weight:g} "
             "for the unperturbed ones (each chosen over three training seeds on the tuning set, `tdcr-lite seed-tuning`).",
             "", f"| policy | base | perturbed | inputs | h_t | surrogate | seed | {head} | ori. (deg) | removes |",
             "| --- |" * 1 + " --- |" * (7 + len(keys) + 1)]
    for name in (n for n in ROWS if n in tab["rows"]):  # the rows' own order (a stored file sorts its keys)
        r = tab["rows"][name]
        cells = " | ".join(f"{r['summary'][k]['position_mm']:.2f}" for k in keys)
        lines.append(f"| {name} | {r['reference_base']} | {'yes' if r['perturbations'] else 'no'} | {r['encoding']} | "
                     f"{'yes' if r['uses_state'] else 'no'} | {r['surrogate']} | {r['seed']} | {cells} | "
                     f"{r['summary']['average']['orientation_deg']:.1f} | {r['removes']} |")
    if tab["augmented_over_dataset_ref_all_seed_pairs"]:
        lines += ["", "Augmented / Dataset ref position ratio over the four pairings of their two seeds:", "",
                  "| speed | min | max |", "| --- | --- | --- |"]
        for k, v in tab["augmented_over_dataset_ref_all_seed_pairs"].items():
            lines.append(f"| {k} | {min(v):.2f} | {max(v):.2f} |")
    return "\n".join(lines) + "\n"


def figure(tab: dict):
    import matplotlib.pyplot as plt

    names = list(tab["rows"])
    keys = tab["speeds"][:-1]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    x = np.arange(len(names))
    for i, k in enumerate(keys):
        ax.bar(x + (i - 1) * 0.27, [tab["rows"][n]["summary"][k]["position_mm"] for n in names], 0.27,
               label=f"{k} mm/s")
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=9)
    ax.set_yscale("log")  # one row that does not track is 20 x the others: a linear axis squashes them
    ax.set_ylim(bottom=1.0)
    ax.set_ylabel("position error on the robot (mm, log scale)")
    ax.grid(axis="y", which="both", lw=0.3, alpha=0.5)
    ax.set_title("Ablation: what each ingredient carries (15 test pairs)")
    ax.legend(fontsize=9)
    fig.tight_layout()
    return fig


def stage(out_dir=None, params: RobotParams = RobotParams(), known: dict | None = None) -> dict:
    """Evaluate every ablation row on the 15 pairs (rows in `known`, Table I's evaluations, are reused); write
    figures/ablation.{json,md,png}."""
    import matplotlib.pyplot as plt

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    known = {k: v for k, v in (known or {}).items() if k in ROWS}
    fresh = evaluate(controllers([n for n in ROWS if n not in known]), trajectories.test_references(params), params)
    evaluated = {name: known.get(name) or fresh[name] for name in ROWS}
    tab = table(evaluated)
    write_json(out / "ablation.json", {**tab, "command": "tdcr-lite reproduce"}, repeats=stored_repeats)
    with atomic_write(out / "ablation.md", "w") as f:  # from the stored numbers: kept when they repeat
        f.write("# Ablation on the synthetic TDCR (`tdcr-lite reproduce`)\n\n" + markdown(read_json(out / "ablation.json")))
    fig = figure(tab)
    save_figure(fig, out / "ablation.png", numbers=out / "ablation.json")
    plt.close(fig)
    return tab
