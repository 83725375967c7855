"""Where augmentation pays: the seed study's difference between the augmented policy and Dataset Ref, path by
path, split into the hold and the tracking, beside each path's distance from home and from the data.

From figures/seeds.json (`studies.seeds`), on every test set both arms ran on:
- per path (its three speeds pooled, step-weighted, over every seed): each arm's error over all runs, its error
  over the runs whose hold succeeded (the reach at the end of the 8 s hold within `seeds.HOLD_FAILURE_MM`), and
  its share of failed holds; the difference Dataset Ref - augmented on both. "Tracking" is the difference with
  the failed holds left out; the rest of the difference is the runs that never reached the first pose.
- each path's start: its distance from the home tip in the drawing plane, and its distance from the nearest
  tip position the robot logged in the data (mm): a start far from home is a long reach during the hold, one far
  from the data is a pose the surrogate learned little about.
- the same differences over the family's paths that start nearer than the letters' nearest start
  (NEAR_START_MM) and over the rest, a split chosen with the study, before its results.

`figure` draws the per-path differences against the start's distance from home.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from tdcr_lite import data, test_paths, trajectories
from tdcr_lite.atomic import atomic_write, read_json, save_figure, write_json
from tdcr_lite.evaluation import stored_repeats
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.coverage import tip_distance_mm
from tdcr_lite.robot import RobotParams

from . import seeds

logger = logging.getLogger(__name__)

PAIR = ("augmented", "non_augmented")  # (with augmentation, without): the headline's pair
GROUPS = ("all", "near_start", "far_start")
NEAR_START_MM = min(test_paths.letters_start_distances_mm())  # the letters' nearest start from home (mm)


def starts(family: list, params: RobotParams = RobotParams()) -> dict:
    """{set: {path: (start distance from home in the plane mm, start tip position (3,) mm)}} for the letters and
    the stored family (`heldout.load_family`)."""
    letters = {name: (d, trajectories.letter_points(name, 1.0, params)[0])
               for name, d in zip(trajectories.LETTERS, test_paths.letters_start_distances_mm())}
    fam = {p.name: (p.start_distance_mm, test_paths.start_point_mm(p, params)) for p in family}
    return {"letters": letters, "letters_robot2": letters, "family": fam}


def _pooled(runs: list) -> dict:
    """Step-weighted error over runs, over the runs that held, and the share that failed to hold."""
    held = [r for r in runs if r["reach_position_mm"] <= seeds.HOLD_FAILURE_MM]
    return {"all_mm": seeds.weighted(runs), "held_mm": seeds.weighted(held) if held else None,
            "failed_holds": 1.0 - len(held) / len(runs), "reach_mm": float(np.mean([r["reach_position_mm"] for r in runs]))}


def _difference(a: dict, b: dict) -> dict:
    """Dataset Ref - augmented on all runs and on the held runs (None where an arm never held)."""
    held = None if a["held_mm"] is None or b["held_mm"] is None else b["held_mm"] - a["held_mm"]
    return {"all_mm": b["all_mm"] - a["all_mm"], "held_mm": held}


def breakdown(report: dict, family: list, dataset: data.Dataset, params: RobotParams = RobotParams()) -> dict:
    """The per-path and per-group differences (module docstring) from a seed study report (figures/seeds.json)."""
    per_set = seeds.by_test_set(report["policies"])
    where = starts(family, params)
    out = {"pair": list(PAIR), "hold_failure_mm": seeds.HOLD_FAILURE_MM, "near_start_mm": NEAR_START_MM, "sets": {}}
    for name, arms in per_set.items():
        if not all(arms.get(a) for a in PAIR):
            continue
        runs = {a: [r for s in arms[a].values() for r in s] for a in PAIR}  # every seed's runs, pooled
        paths = list(dict.fromkeys(r["trajectory"] for r in runs[PAIR[0]]))
        distance = tip_distance_mm(np.array([where[name][p][1] for p in paths]), dataset)
        rows = {}
        for p, d_data in zip(paths, distance):
            pooled = {a: _pooled([r for r in runs[a] if r["trajectory"] == p]) for a in PAIR}
            rows[p] = {"start_from_home_mm": float(where[name][p][0]), "start_from_data_mm": float(d_data),
                       **{a: pooled[a] for a in PAIR}, "difference": _difference(pooled[PAIR[0]], pooled[PAIR[1]])}
        groups = {"all": paths}
        if name == "family":
            groups["near_start"] = [p for p in paths if rows[p]["start_from_home_mm"] < NEAR_START_MM]
            groups["far_start"] = [p for p in paths if rows[p]["start_from_home_mm"] >= NEAR_START_MM]
        summary = {}
        for g, members in groups.items():
            pooled = {a: _pooled([r for r in runs[a] if r["trajectory"] in members]) for a in PAIR}
            summary[g] = {"paths": len(members), **pooled, "difference": _difference(pooled[PAIR[0]], pooled[PAIR[1]])}
        out["sets"][name] = {"paths": rows, "groups": summary}
    return out


def markdown(tab: dict) -> str:
    """The groups of every set, then each path, as tables."""
    a, b = tab["pair"]
    lines = [f"Dataset Ref ({b}) - augmented ({a}) position error, mm, over every seed and speed: on all runs, and "
             f"on the runs whose hold succeeded (reach within {tab['hold_failure_mm']:g} mm at the end of the hold). "
             "Positive: augmentation pays.", ""]

    def held(v):
        return "-" if v is None else f"{v:.2f}"

    lines += ["| set | paths | all runs | held runs | failed holds augmented / Dataset Ref |", "| --- |" + " --- |" * 4]
    for name in seeds.in_order(tab["sets"], seeds.TEST_SETS):
        s = tab["sets"][name]
        for g in seeds.in_order(s["groups"], GROUPS):
            row = s["groups"][g]
            label = name if g == "all" else f"{name}, start {'<' if g == 'near_start' else '>='} {tab['near_start_mm']:.0f} mm"
            lines.append(f"| {label} | {row['paths']} | {row['difference']['all_mm']:.2f} | "
                         f"{held(row['difference']['held_mm'])} | {row[a]['failed_holds']:.0%} / {row[b]['failed_holds']:.0%} |")
    for name in seeds.in_order(tab["sets"], seeds.TEST_SETS):
        s = tab["sets"][name]
        lines += ["", f"Per path on {name}:", "", "| path | start from home (mm) | start from data (mm) | augmented | "
                  "Dataset Ref | difference, all | difference, held | failed holds augmented / Dataset Ref |",
                  "| --- |" + " --- |" * 7]
        for p, r in sorted(s["paths"].items(), key=lambda kv: kv[1]["start_from_home_mm"]):
            lines.append(f"| {p} | {r['start_from_home_mm']:.1f} | {r['start_from_data_mm']:.1f} | {r[a]['all_mm']:.2f} | "
                         f"{r[b]['all_mm']:.2f} | {r['difference']['all_mm']:.2f} | {held(r['difference']['held_mm'])} | "
                         f"{r[a]['failed_holds']:.0%} / {r[b]['failed_holds']:.0%} |")
    return "\n".join(lines) + "\n"


def figure(tab: dict):
    """Per path, Dataset Ref - augmented (mm) against the start's distance from home: all runs, and the runs whose
    hold succeeded; colour: Dataset Ref's share of failed holds."""
    import matplotlib.pyplot as plt

    a, b = tab["pair"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True, layout="constrained")
    markers = {"letters": "s", "family": "o"}
    for ax, key, title in zip(axes, ("all_mm", "held_mm"), ("all runs", "runs whose hold succeeded")):
        for name, marker in markers.items():
            if name not in tab["sets"]:
                continue
            rows = [r for r in tab["sets"][name]["paths"].values() if r["difference"][key] is not None]
            art = ax.scatter([r["start_from_home_mm"] for r in rows], [r["difference"][key] for r in rows],
                             c=[r[b]["failed_holds"] for r in rows], cmap="viridis", vmin=0, vmax=1, marker=marker,
                             edgecolors="k", linewidths=0.5, s=45, label=f"{name} ({len(rows)} paths)")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axvline(tab["near_start_mm"], color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("start's distance from home (mm)")
        ax.set_title(f"Dataset Ref - augmented, {title}", fontsize=10)
        ax.grid(lw=0.3, alpha=0.5)
    axes[0].set_ylabel("position error difference (mm); > 0: augmentation pays")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.colorbar(art, ax=axes, label="Dataset Ref's share of failed holds", fraction=0.04, pad=0.01)
    return fig


def stage(out_dir=None, data_path=None) -> dict:
    """From out_dir/seeds.json (default figures/): write out_dir/seed_breakdown.{json,md,png}."""
    import matplotlib.pyplot as plt

    from .heldout import load_family

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    tab = breakdown(read_json(out / "seeds.json"), load_family(), data.load(data_path or artefacts.path(artefacts.DATASET)))
    write_json(out / "seed_breakdown.json", {**tab, "command": "tdcr-lite seeds"}, repeats=stored_repeats)
    with atomic_write(out / "seed_breakdown.md", "w") as f:
        f.write("# Where augmentation pays (`tdcr-lite seeds`)\n\n" + markdown(read_json(out / "seed_breakdown.json")))
    fig = figure(tab)
    save_figure(fig, out / "seed_breakdown.png", numbers=out / "seed_breakdown.json")
    plt.close(fig)
    for name, s in tab["sets"].items():
        d = s["groups"]["all"]["difference"]
        logger.info(f"  {name}: Dataset Ref - augmented {d['all_mm']:.2f} mm on all runs, "
            + ("-" if d["held_mm"] is None else f"{d['held_mm']:.2f}") + " mm on the held ones")
    return tab
