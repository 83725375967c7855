"""The floor: the oracle (`tdcr_lite.oracle`, MPPI through exact copies of the true robot) on Table I's 15 pairs,
and every Table I controller's error as a multiple of it.

Its settings are chosen on the tuning figure eight at the three speeds, never on a test letter (`tune`, writing
figures/oracle_tuning.json); `stage` runs the chosen planner on the 15 pairs, with the horizon and the sample count
each doubled to show whether the floor has converged, and writes figures/oracle.json. Expensive by design (K x H
robot-steps per control step): `tdcr-lite oracle` reruns it; the main job only reads the stored file.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, replace
from pathlib import Path

from .. import trajectories
from ..atomic import write_json
from ..bptt import CostWeights
from ..evaluation import summarise, track_many
from ..oracle import OracleConfig, OracleController
from . import config
from .tuning import TUNING

CANDIDATES = {  # name -> planner settings tried on the tuning figure eight
    "sigma3_T0.1": OracleConfig(noise_mm_s=3.0, temperature=0.1),
    "sigma6_T0.1": OracleConfig(noise_mm_s=6.0, temperature=0.1),
    "sigma6_T0.3": OracleConfig(noise_mm_s=6.0, temperature=0.3),
    "sigma12_T0.1": OracleConfig(noise_mm_s=12.0, temperature=0.1),
}


def run(cfg: OracleConfig, references: list) -> dict:
    """The oracle on the references, one batch: summarise(...) plus its cost (robot-steps, seconds)."""
    oracle = OracleController(cfg)
    t0 = time.perf_counter()
    results = track_many(oracle, references)
    seconds = time.perf_counter() - t0
    steps = sum(r.steps for r in results)
    return {"summary": {str(k): v for k, v in summarise(results).items()},
            "runs": [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "position_mm": r.position_mm,
                      "orientation_deg": r.orientation_deg} for r in results],
            "planning_robot_steps_per_control_step": cfg.samples * cfg.horizon_steps * cfg.iterations,
            "seconds": seconds, "seconds_per_trajectory": seconds / len(references), "tracking_steps": steps}


def tune(out_dir=None, log=print) -> dict:
    """Each candidate on the tuning figure eight at the three speeds; the lowest step-weighted position error
    wins. Writes figures/oracle_tuning.json."""
    refs = [trajectories.letter(TUNING[0], v) for v in trajectories.SPEEDS_MM_S]
    rows = {}
    for name, cfg in CANDIDATES.items():
        r = run(cfg, refs)
        rows[name] = {"config": asdict(cfg), "summary": r["summary"], "seconds": r["seconds"]}
        log(f"  oracle {name}: figure eight {r['summary']['average']['position_mm']:.2f} mm, "
            f"{r['summary']['average']['orientation_deg']:.2f} deg ({r['seconds']:.0f} s)")
    best = min(rows, key=lambda n: rows[n]["summary"]["average"]["position_mm"])
    report = {"rows": rows, "best": best, "tuning_trajectory": TUNING[0], "command": "tdcr-lite oracle"}
    write_json(Path(out_dir or config.path(config.FIGURES)) / "oracle_tuning.json", report)
    return report


def stage(out_dir=None, log=print, tuned: dict | None = None) -> dict:
    """The chosen oracle on the 15 pairs, and with H and K each doubled; each Table I controller's error as a
    multiple of the floor per speed (from figures/table1.json). Writes figures/oracle.json."""
    out = Path(out_dir or config.path(config.FIGURES))
    tuned = tuned or json.loads((out / "oracle_tuning.json").read_text())
    stored = tuned["rows"][tuned["best"]]["config"]
    chosen = OracleConfig(**{**stored, "weights": CostWeights(**stored["weights"])})
    refs = trajectories.test_references()
    runs = {}
    for name, cfg in (("chosen", chosen), ("horizon_x2", replace(chosen, horizon_steps=2 * chosen.horizon_steps)),
                      ("samples_x2", replace(chosen, samples=2 * chosen.samples))):
        runs[name] = {"config": asdict(cfg), **run(cfg, refs)}
        avg = runs[name]["summary"]["average"]
        log(f"  oracle {name}: {avg['position_mm']:.2f} mm, {avg['orientation_deg']:.2f} deg "
            f"({runs[name]['seconds']:.0f} s, {runs[name]['planning_robot_steps_per_control_step']} robot-steps "
            "per control step)")
    floor = runs["chosen"]["summary"]
    change = {name: runs[name]["summary"]["average"]["position_mm"] / floor["average"]["position_mm"] - 1
              for name in ("horizon_x2", "samples_x2")}
    table = json.loads((out / "table1.json").read_text())["rows"]
    multiples = {name: {k: row[k]["position_mm"] / floor[k]["position_mm"] for k in floor} for name, row in table.items()}
    report = {"runs": runs, "relative_change_when_doubled": change, "multiples_of_the_floor": multiples,
              "privileged": "plans through exact copies of the true robot's state: a floor, not a controller",
              "command": "tdcr-lite oracle"}
    write_json(out / "oracle.json", report)
    return report
