"""Table I on a held-out test family beside the five letters (`tdcr-lite heldout`).

The family (`tdcr_lite.test_paths`: 21 paths, seeded, reachable, no copy of a data path, never tuned on) is placed
once by `make_family` and stored in FAMILY_FILE, so that every run evaluates the same paths; `load_family` checks
the file. The stage tracks it at Table I's three speeds, on the robot with Table I's protocol (the same start, the
same evaluation seed), with Table I's controllers, and writes figures/heldout.{json,md}: each controller's
step-weighted errors on the family beside its Table I row on the letters, and the ratios Table I is read by.
"""
from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np

from tdcr_lite import data, test_paths, trajectories
from tdcr_lite.atomic import atomic_write, read_json, write_json
from tdcr_lite.evaluation import stored_repeats
from tdcr_lite.jacobian import JacobianController, SpeedScheduledJacobian
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.table1 import controllers, evaluate
from tdcr_lite.paper.training import entry

from . import resumable

logger = logging.getLogger(__name__)

FAMILY_FILE = "data_sample/test_family.json"
FORMAT = "tdcr_lite.test_family"


def make_family(out=None, data_path=None) -> Path:
    """Place the family (`test_paths.family`, minutes: every placement's reachability is checked) against the
    shipped dataset's paths and write it to out (default FAMILY_FILE) atomically."""
    dataset = data.load(data_path or artefacts.path(artefacts.DATASET))
    family = test_paths.family(test_paths.session_paths(dataset))
    record = {"format": FORMAT, "family_seed": test_paths.FAMILY_SEED, "dataset_obs_sha256": dataset.meta["sha256"]["obs"],
              "command": "tdcr-lite heldout --place",
              "paths": [{"name": p.name, "plane_mm": np.round(p.plane_mm, 6).tolist(), "depth_mm": round(p.depth_mm, 6),
                         "start_distance_mm": round(p.start_distance_mm, 6)} for p in family]}
    out = Path(out or artefacts.path(FAMILY_FILE))
    with atomic_write(out, "w") as f:
        json.dump(record, f, indent=1)
        f.write("\n")
    return out


def load_family(path=None) -> list:
    """The stored family [test_paths.TestPath]; ValueError naming the file and the field when it is not one."""
    path = Path(path or artefacts.path(FAMILY_FILE))
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no test family stored; run `tdcr-lite heldout --place`")
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable test family ({type(exc).__name__})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT or not isinstance(record.get("paths"), list):
        raise ValueError(f"{path}: expected a {FORMAT!r} record with a list of paths")
    out = []
    for k, p in enumerate(record["paths"]):
        try:
            plane = np.asarray(p["plane_mm"], dtype=np.float64)
            item = test_paths.TestPath(str(p["name"]), plane, float(p["depth_mm"]), float(p["start_distance_mm"]))
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{path}: paths[{k}]: expected name, plane_mm (N, 2), depth_mm, start_distance_mm") from None
        if plane.ndim != 2 or plane.shape[1] != 2 or len(plane) < 2 or not np.isfinite(plane).all():
            raise ValueError(f"{path}: paths[{k}].plane_mm: expected a finite (N >= 2, 2) polyline, mm")
        out.append(item)
    return out


def identity(name: str, controller) -> dict:
    """What a controller's runs depend on beyond the family and the robot: a Jacobian's settings (per speed where it
    has them), a policy's checkpoint weight digest."""
    if isinstance(controller, SpeedScheduledJacobian):
        return {"jacobian_per_speed": {str(v): asdict(c) for v, c in sorted(controller.by_speed.items())}}
    if isinstance(controller, JacobianController):
        return {"jacobian": asdict(controller.config)}
    return {"sha256": resumable.digest(artefacts.path(entry(name)[0]))}


def stage(out_dir=None, family_path=None, names=None, reuse: bool = False) -> dict:
    """Table I's controllers (`table1.controllers`, or the shipped policies `names` with every Jacobian variant)
    on the stored family at the three speeds; write figures/heldout.{json,md}. reuse: keep the stored rows of the
    controllers whose `identity` and family file are unchanged (the runs are deterministic), evaluate the rest."""
    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    letters = read_json(out / "table1.json")["rows"]  # read before the evaluation: a missing file is named now
    family_file = Path(family_path or artefacts.path(FAMILY_FILE))
    family = load_family(family_file)
    family_digest = hashlib.sha256(family_file.read_bytes()).hexdigest()
    references = test_paths.references(family)
    sweep = read_json(artefacts.path(artefacts.JACOBIAN_SWEEP))
    ctrls = controllers(sweep, names=names)
    identities = {name: identity(name, c) for name, c in ctrls.items()}
    stored = read_json(out / "heldout.json") if reuse and (out / "heldout.json").is_file() else {}
    kept = {name for name in ctrls if stored.get("family_sha256") == family_digest
            and stored.get("identities", {}).get(name) == identities[name] and name in stored.get("runs", {})}
    if kept:
        logger.info(f"  kept the stored runs of {', '.join(sorted(kept))}")
    evaluated = evaluate({n: c for n, c in ctrls.items() if n not in kept}, references)
    speeds = [str(v) for v in trajectories.SPEEDS_MM_S]
    rows, runs = {}, {}
    for name in ctrls:
        if name in kept:
            rows[name] = {"family": stored["rows"][name]["family"], "letters": letters.get(name)}
            runs[name] = stored["runs"][name]
            continue
        e = evaluated[name]
        rows[name] = {"family": {str(k): {f: v[f] for f in ("position_mm", "orientation_deg")}
                                 for k, v in e["summary"].items()}, "letters": letters.get(name)}
        runs[name] = [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps,
                       "position_mm": r.position_mm, "reach_position_mm": r.reach_position_mm} for r in e["results"]]
    report = {"command": "tdcr-lite heldout", "family_file": FAMILY_FILE, "family_sha256": family_digest,
              "speeds_mm_s": list(trajectories.SPEEDS_MM_S),
              "paths": [{"name": p.name, "start_distance_mm": p.start_distance_mm} for p in family],
              "rows": rows, "ratios": ratios(rows, speeds), "identities": identities, "runs": runs}
    write_json(out / "heldout.json", report, repeats=stored_repeats)
    with atomic_write(out / "heldout.md", "w") as f:
        f.write(markdown(read_json(out / "heldout.json")))
    return report


def ratios(rows: dict, speeds: list) -> dict:
    """The ratios Table I is read by, on each set: augmented / Dataset Ref and augmented / the best Jacobian
    (the lowest position error among the Jacobian rows at that speed), per speed and on average."""
    out = {}
    for where in ("family", "letters"):
        if any(rows.get(n, {}).get(where) is None for n in ("augmented", "non_augmented")):
            continue
        keys = speeds + ["average"]
        jac = [n for n in rows if n.startswith("jacobian") and rows[n][where] is not None]
        out[where] = {k: {"augmented_over_dataset_ref": rows["augmented"][where][k]["position_mm"]
                          / rows["non_augmented"][where][k]["position_mm"],
                          "augmented_over_best_jacobian": rows["augmented"][where][k]["position_mm"]
                          / min(rows[n][where][k]["position_mm"] for n in jac) if jac else None} for k in keys}
    return out


def markdown(report: dict) -> str:
    """Position error (mm) per controller on the held-out family beside the letters, from the stored report."""
    speeds = [f"{v:g}" for v in report["speeds_mm_s"]]
    keys = [str(float(v)) for v in report["speeds_mm_s"]] + ["average"]
    lines = ["# Table I on the held-out test family (`tdcr-lite heldout`)", "",
             f"{len(report['paths'])} paths (`tdcr_lite.test_paths`, stored in `{report['family_file']}`) at "
             + " / ".join(speeds) + " mm/s on the robot, Table I's protocol. Position error, mm, step-weighted: "
             "on the family, then on the letters (Table I).", "",
             "| controller | " + " | ".join(f"{s} mm/s family | letters" for s in speeds) + " | average family | letters |",
             "| --- | " + " | ".join("--- | ---" for _ in keys) + " |"]
    for name, row in report["rows"].items():
        cells = [f"{row['family'][k]['position_mm']:.2f} | "
                 + (f"{row['letters'][k]['position_mm']:.2f}" if row["letters"] else "-") for k in keys]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for where, r in report["ratios"].items():
        lines.append("")
        lines.append(f"On the {where}: augmented / Dataset Ref "
                     + " / ".join(f"{r[k]['augmented_over_dataset_ref']:.2f}" for k in keys)
                     + "; augmented / best Jacobian " + " / ".join(
                         "-" if r[k]["augmented_over_best_jacobian"] is None else f"{r[k]['augmented_over_best_jacobian']:.2f}"
                         for k in keys) + " (per speed, then average).")
    return "\n".join(lines) + "\n"
