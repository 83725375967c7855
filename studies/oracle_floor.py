"""The floor: the oracle (`studies.oracle`, MPPI through exact copies of the true robot) on Table I's 15 pairs,
and every Table I controller's error as a multiple of it; beside it the same planner through the learned surrogate
(`mpc.SurrogateMPCController`): what model-based control with the learned model alone achieves.

The oracle's settings are chosen on the tuning figure eight at the three speeds, never on a test letter (`tune`,
writing figures/oracle_tuning.json); `stage` runs the chosen planner on the 15 pairs, with the horizon halved and
doubled and the sample count doubled to show whether the floor has converged, and writes figures/oracle.json.
`surrogate_stage` chooses the surrogate planner's settings the same way and runs it on the 15 pairs
(figures/surrogate_mpc.json). Expensive by design (K x H model steps per control step): `tdcr-lite oracle` reruns
them; the main job only reads the stored files.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, replace
from pathlib import Path

from tdcr_lite import trajectories
from tdcr_lite.atomic import read_json, rounded, write_json
from tdcr_lite.bptt import CostWeights
from tdcr_lite.evaluation import stored_repeats, summarise, track_many
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.training import shipped_surrogate
from .tuning import TUNING

from .mpc import MPPIConfig, SurrogateMPCController
from .oracle import OracleController

logger = logging.getLogger(__name__)

CANDIDATES = {  # name -> planner settings tried on the tuning figure eight
    "sigma3_T0.1": MPPIConfig(noise_mm_s=3.0, temperature=0.1),
    "sigma6_T0.1": MPPIConfig(noise_mm_s=6.0, temperature=0.1),
    "sigma6_T0.3": MPPIConfig(noise_mm_s=6.0, temperature=0.3),
    "sigma12_T0.1": MPPIConfig(noise_mm_s=12.0, temperature=0.1),
    # beyond the edges of the grid above, where its best lies (the smallest sigma, the smallest temperature, one
    # iteration): half the sigma, a third of the temperature, two iterations per control step
    "sigma1.5_T0.1": MPPIConfig(noise_mm_s=1.5, temperature=0.1),
    "sigma3_T0.03": MPPIConfig(noise_mm_s=3.0, temperature=0.03),
    "sigma3_T0.1_2iterations": MPPIConfig(noise_mm_s=3.0, temperature=0.1, iterations=2),
}


# Through the surrogate, motion along the configuration's redundant directions (which the model predicts poorly
# far from its data) must cost something, or the plan wanders off along them during the hold (tried on the
# figure eight: with beta = 0 the tip ends the 8 s hold 58 mm from the first pose). beta is the position-only
# policy's motion weight of eq. (9) (`CostWeights.motion`); the oracle, planning on exact copies, needs none.
SURROGATE_CANDIDATES = {  # name -> planner settings tried on the tuning figure eight
    f"sigma{sigma:g}_beta{beta:g}": MPPIConfig(noise_mm_s=sigma, weights=CostWeights(action=0.0, motion=beta))
    for sigma in (3.0, 6.0) for beta in (1e-4, 1e-3)
}


def run(cfg: MPPIConfig, references: list, model=None) -> dict:
    """The oracle (or, with the surrogate model, the surrogate MPC) on the references, one batch: summarise(...)
    plus its cost (model steps per control step, seconds)."""
    controller = OracleController(cfg) if model is None else SurrogateMPCController(model, cfg)
    t0 = time.perf_counter()
    results = track_many(controller, references)
    seconds = time.perf_counter() - t0
    steps = sum(r.steps for r in results)
    return {"summary": {str(k): v for k, v in summarise(results).items()},
            "runs": [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "position_mm": r.position_mm,
                      "orientation_deg": r.orientation_deg} for r in results],
            f"planning_{'robot' if model is None else 'surrogate'}_steps_per_control_step":
                cfg.samples * cfg.horizon_steps * cfg.iterations,
            "seconds": seconds, "seconds_per_trajectory": seconds / len(references), "tracking_steps": steps}


def _choose(candidates: dict, model=None, label="oracle", known: dict | None = None) -> dict:
    """Each candidate on the tuning figure eight at the three speeds; the lowest step-weighted position error wins.
    known: stored rows {name: {"config", ...}}; one whose settings are the candidate's is kept (the runs are
    deterministic)."""
    refs = [trajectories.letter(TUNING[0], v) for v in trajectories.SPEEDS_MM_S]
    rows = {}
    for name, cfg in candidates.items():
        if name in (known or {}) and same_settings(known[name], cfg):
            rows[name] = known[name]
            continue
        r = run(cfg, refs, model)
        rows[name] = {"config": asdict(cfg), "summary": r["summary"], "seconds": r["seconds"]}
        logger.info(f"  {label} {name}: figure eight {r['summary']['average']['position_mm']:.2f} mm, "
            f"{r['summary']['average']['orientation_deg']:.2f} deg ({r['seconds']:.0f} s)")
    best = min(rows, key=lambda n: rows[n]["summary"]["average"]["position_mm"])
    return {"rows": rows, "best": best, "tuning_trajectory": TUNING[0], "command": "tdcr-lite oracle"}


def same_settings(row: dict, cfg: MPPIConfig) -> bool:
    """Whether a stored row (its "config", floats rounded as stored) holds the settings cfg."""
    return rounded(row["config"]) == rounded(json.loads(json.dumps(asdict(cfg))))


def chosen_config(tuned: dict) -> MPPIConfig:
    """The tuning's winner: its candidate's exact settings where CANDIDATES still holds it (the stored file
    rounds the weights), else the stored row's."""
    best, row = tuned["best"], tuned["rows"][tuned["best"]]
    return CANDIDATES[best] if best in CANDIDATES and same_settings(row, CANDIDATES[best]) else stored_config(row)


def stored_config(row: dict) -> MPPIConfig:
    """The planner settings of a stored row (figures/oracle_tuning.json, surrogate_mpc.json)."""
    stored = row["config"]
    return MPPIConfig(**{**stored, "weights": CostWeights(**stored["weights"])})


def read_tuning(path) -> dict:
    """A stored oracle tuning (figures/oracle_tuning.json), checked: 'rows' {name: {'config': planner settings}}
    and 'best' one of them, whose settings make an MPPIConfig. ValueError naming the file and the field."""
    path = Path(path)
    try:
        tuned = json.loads(path.read_text())
        row = tuned["rows"][tuned["best"]]
        stored_config(row)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not an oracle tuning (expected 'rows' {{name: {{'config': ...}}}} and 'best' "
                         f"naming one, with valid planner settings; {type(exc).__name__}: {exc}); rerun "
                         "`tdcr-lite oracle --tune`") from None
    return tuned


def tune(out_dir=None, reuse: bool = False) -> dict:
    """The oracle's candidates on the tuning figure eight. Writes figures/oracle_tuning.json; reuse keeps each
    stored row whose settings are unchanged."""
    path = Path(out_dir or artefacts.path(artefacts.FIGURES)) / "oracle_tuning.json"
    known = read_tuning(path)["rows"] if reuse and path.is_file() else None
    report = _choose(CANDIDATES, known=known)
    write_json(path, report, repeats=stored_repeats)
    return report


def surrogate_stage(out_dir=None) -> dict:
    """The surrogate MPC: its settings chosen on the tuning figure eight, then the 15 pairs, each controller's error
    as a multiple of its (from figures/table1.json). Writes figures/surrogate_mpc.json."""
    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    model = shipped_surrogate()
    tuning = _choose(SURROGATE_CANDIDATES, model, "surrogate MPC")
    chosen = stored_config(tuning["rows"][tuning["best"]])
    result = run(chosen, trajectories.test_references(), model)
    avg = result["summary"]["average"]
    logger.info(f"  surrogate MPC: {avg['position_mm']:.2f} mm, {avg['orientation_deg']:.2f} deg ({result['seconds']:.0f} s)")
    report = {"tuning": tuning, "chosen": {"config": asdict(chosen), **result},
              "deployable": "plans through the learned surrogate from its estimated state, reading only o_t and a_{t-1}",
              "command": "tdcr-lite oracle"}
    write_json(out / "surrogate_mpc.json", report, repeats=stored_repeats)
    return report


def stage(out_dir=None, tuned: dict | None = None, reuse: bool = False) -> dict:
    """The chosen oracle on the 15 pairs, with H halved and doubled and K doubled; each Table I controller's error
    as a multiple of the floor per speed (from figures/table1.json). reuse: keep a stored run whose settings are
    unchanged (the runs are deterministic). Writes figures/oracle.json."""
    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    table = read_json(out / "table1.json")["rows"]  # read before the runs: a missing file is named now
    tuned = tuned or read_tuning(out / "oracle_tuning.json")
    chosen = chosen_config(tuned)
    refs = trajectories.test_references()
    stored = read_json(out / "oracle.json")["runs"] if reuse and (out / "oracle.json").is_file() else {}
    runs = {}
    for name, cfg in (("chosen", chosen), ("horizon_half", replace(chosen, horizon_steps=chosen.horizon_steps // 2)),
                      ("horizon_x2", replace(chosen, horizon_steps=2 * chosen.horizon_steps)),
                      ("samples_x2", replace(chosen, samples=2 * chosen.samples))):
        if name in stored and same_settings(stored[name], cfg):
            runs[name] = stored[name]  # the same settings: a deterministic run, kept
        else:
            runs[name] = {"config": asdict(cfg), **run(cfg, refs)}
        avg = runs[name]["summary"]["average"]
        logger.info(f"  oracle {name}: {avg['position_mm']:.2f} mm, {avg['orientation_deg']:.2f} deg "
            f"({runs[name]['seconds']:.0f} s, {runs[name]['planning_robot_steps_per_control_step']} robot-steps "
            "per control step)")
    floor = runs["chosen"]["summary"]
    change = {name: runs[name]["summary"]["average"]["position_mm"] / floor["average"]["position_mm"] - 1
              for name in ("horizon_half", "horizon_x2", "samples_x2")}
    multiples = {name: {k: row[k]["position_mm"] / floor[k]["position_mm"] for k in floor} for name, row in table.items()}
    report = {"runs": runs, "relative_change": change, "multiples_of_the_floor": multiples,
              "privileged": "plans through exact copies of the true robot's state: a floor, not a controller",
              "command": "tdcr-lite oracle"}
    write_json(out / "oracle.json", report, repeats=stored_repeats)
    return report
