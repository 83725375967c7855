"""Table I and Fig. 2: the shipped policies and the swept Jacobian baseline tracking the test letters on the robot.

Every number here comes from closed-loop runs on the synthetic robot (`evaluation.track_many`), never the
surrogate. The shipped policies are `config.SHIPPED`; the Jacobian variants take the best gain, damping and
rotation weight of each mode from the documented sweep on the tuning set (`jacobian_sweep.sweep_jacobian`): one setting for
every speed, and (`PER_SPEED_ROWS`) the best of every mode and setting at each speed.
"""
from __future__ import annotations

import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import trajectories
from ..atomic import atomic_write, read_json, save_figure, write_json
from ..evaluation import HOLD_S, SUMMARY_FIELDS, evaluate_all, stored_repeats
from ..jacobian import JacobianController, SpeedScheduledJacobian
from ..plots import controller_style
from ..robot import RobotParams
from . import artefacts, config
from .training import shipped_controller, shipped_surrogate, training_record
from .jacobian_sweep import jacobian_config, per_speed_configs

logger = logging.getLogger(__name__)

ROW_LABELS = {
    "augmented": "Ours (w/ augmentation)",
    "non_augmented": "Dataset ref (w/o aug.)",
    "jacobian_hybrid": "Jacobian-based (hybrid)",
    "jacobian_feedback": "Jacobian feedback-only",
    "jacobian_feedforward": "Jacobian feedforward-only",
    "jacobian_hybrid_position": "Jacobian-based (hybrid), tuned for position",
    "jacobian_feedback_position": "Jacobian feedback-only, tuned for position",
    "jacobian_per_speed": "Jacobian, swept at each speed",
    "jacobian_per_speed_position": "Jacobian, swept at each speed for position",
    "position_only": "Ours (pos-only; references relative to the pose, unlike the paper's inputs)",
    "measured_ref": "Measured future poses (w/o aug.; not in the paper)",
    "augmented_relative": "Ours, references relative to the pose (beyond the paper)",
}
# The paper's Table I (position mm, orientation deg) at 23 / 38 / 58 mm/s and the step average.
PAPER_TABLE1 = {
    "augmented": [(12.49, 4.9), (14.04, 6.4), (18.96, 6.9), (14.25, 5.8)],
    "non_augmented": [(25.32, 7.2), (30.39, 8.2), (36.10, 10.0), (29.00, 8.1)],
    "jacobian_hybrid": [(24.46, 23.1), (32.97, 21.9), (43.61, 20.9), (30.84, 22.3)],
    "position_only": [(9.79, None), (13.41, None), (17.27, None), (12.37, None)],
}
PAPER_LABELS = {**ROW_LABELS, "position_only": "Ours (pos-only)"}  # the paper's rows, its own inputs
FIG2_SPEED_MM_S = 38.0
PER_SPEED_ROWS = {"jacobian_per_speed": "best_per_speed", "jacobian_per_speed_position": "best_position_per_speed"}
#   the Jacobian rows with a setting per speed (any mode), and the sweep's field they come from


def controllers(sweep: dict, params: RobotParams = RobotParams(), names=None, jacobian_modes=None) -> dict:
    """The Table I controllers: the shipped policies `names` (default all; with the shipped surrogate as state
    estimator) and the Jacobian variants `jacobian_modes` (default all three) at their best swept gain and damping."""
    names = list(config.SHIPPED) if names is None else list(names)
    model = shipped_surrogate() if names else None
    out = {name: shipped_controller(name, model) for name in names}
    for mode in sweep["best"] if jacobian_modes is None else jacobian_modes:
        out[f"jacobian_{mode}"] = JacobianController(jacobian_config(sweep["best"][mode]), params)
    for mode, row in sweep.get("best_position", {}).items():  # never a weaker baseline on position than this
        if mode != "feedforward" and (jacobian_modes is None or mode in jacobian_modes):
            out[f"jacobian_{mode}_position"] = JacobianController(jacobian_config(row), params)
    if jacobian_modes is None:  # a setting per speed, as the sweep at each speed picks it
        for name, field in PER_SPEED_ROWS.items():
            if field in sweep:
                out[name] = SpeedScheduledJacobian(per_speed_configs(sweep[field]), params)
    return out


def evaluate(controllers_: dict, references: list, params: RobotParams = RobotParams()) -> dict:
    """Track every reference with every controller: {name: {'results': [TrackingResult], 'summary', 'seconds'}}."""
    out = {}
    for name, ctrl in controllers_.items():
        t0 = time.perf_counter()
        results, summary = evaluate_all(ctrl, references, params)
        out[name] = {"results": results, "summary": summary, "seconds": time.perf_counter() - t0}
        avg = summary["average"]
        logger.info(f"  {name:22s} {avg['position_mm']:6.2f} mm {avg['orientation_deg']:5.2f} deg "
            f"({out[name]['seconds']:.0f} s for {len(references)} runs)")
    return out


def table(evaluated: dict) -> dict:
    """Table I as numbers: {name: {speed or 'average': {position_mm, orientation_deg, smoothness_mm_s}}} plus the
    per-run rows and the ratios Table I is read by (augmented against the best Jacobian and the non-augmented)."""
    speeds = list(trajectories.SPEEDS_MM_S)
    rows = {name: {str(k): v for k, v in e["summary"].items()} for name, e in evaluated.items()}
    runs = {name: [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps,
                    **{k: getattr(r, k) for k in SUMMARY_FIELDS}} for r in e["results"]]
            for name, e in evaluated.items()}
    checks = {}
    jac = [n for n in rows if n.startswith("jacobian_")]
    if "augmented" in rows and jac:
        for s in speeds + ["average"]:
            key = str(s)
            aug = rows["augmented"][key]
            best_jac = min(jac, key=lambda n: rows[n][key]["position_mm"])
            c = {"best_jacobian": best_jac,
                 "position_ratio_to_best_jacobian": aug["position_mm"] / rows[best_jac][key]["position_mm"],
                 "orientation_below_jacobian": aug["orientation_deg"] < rows["jacobian_hybrid"][key]["orientation_deg"]
                 if "jacobian_hybrid" in rows else None}
            if "non_augmented" in rows:
                c["position_ratio_to_non_augmented"] = aug["position_mm"] / rows["non_augmented"][key]["position_mm"]
                c["orientation_ratio_to_non_augmented"] = (aug["orientation_deg"]
                                                           / rows["non_augmented"][key]["orientation_deg"])
            if "position_only" in rows:
                c["position_only_not_worse"] = rows["position_only"][key]["position_mm"] <= aug["position_mm"]
            checks[key] = c
    return {"rows": rows, "runs": runs, "checks": checks, "speeds_mm_s": speeds}


FLOOR_LABEL = "The floor: oracle through copies of the true robot (privileged)"
SURROGATE_MPC_LABEL = "The same planner through the learned surrogate (deployable)"


def markdown(tab: dict, floor: dict | None = None, surrogate_mpc: dict | None = None) -> str:
    """Table I in the paper's layout, this reproduction beside the paper's numbers; with floor (the stored oracle's
    summary, `oracle_floor`) and surrogate_mpc (the stored surrogate MPC's), their rows under the controllers'."""
    keys = [str(s) for s in tab["speeds_mm_s"]] + ["average"]
    head = " | ".join(f"{k} mm/s pos. (mm) | ori. (deg)" if k != "average" else "step average pos. (mm) | ori. (deg)"
                      for k in keys)
    lines = [f"| method | {head} |", "| --- |" + " --- |" * (2 * len(keys))]
    for name in ROW_LABELS:
        if name not in tab["rows"]:
            continue
        r = tab["rows"][name]
        cells = " | ".join(f"{r[k]['position_mm']:.2f} | {r[k]['orientation_deg']:.1f}" for k in keys)
        lines.append(f"| {ROW_LABELS[name]} | {cells} |")
    for label, summary in ((SURROGATE_MPC_LABEL, surrogate_mpc), (FLOOR_LABEL, floor)):
        if summary:
            cells = " | ".join(f"{summary[k]['position_mm']:.2f} | {summary[k]['orientation_deg']:.1f}" for k in keys)
            lines.append(f"| {label} (`tdcr-lite oracle`) | {cells} |")
    lines += ["", "The paper's Table I (real robot):", "", f"| method | {head} |", "| --- |" + " --- |" * (2 * len(keys))]
    for name, vals in PAPER_TABLE1.items():
        cells = " | ".join(f"{p:.2f} | {'-' if o is None else f'{o:.1f}'}" for p, o in vals)
        lines.append(f"| {PAPER_LABELS[name]} | {cells} |")
    lines += ["", f"Reaching error at the end of the {HOLD_S:g} s hold on the first reference pose, before tracking "
              "(average over the runs):", "", "| method | position (mm) | orientation (deg) |", "| --- | --- | --- |"]
    for name in ROW_LABELS:
        if name in tab["rows"] and "reach_position_mm" in tab["rows"][name]["average"]:
            r = tab["rows"][name]["average"]
            lines.append(f"| {ROW_LABELS[name]} | {r['reach_position_mm']:.2f} | {r['reach_orientation_deg']:.1f} |")
    if tab["checks"]:
        lines += ["", "| speed | augmented / best Jacobian (pos.) | augmented / Dataset ref (pos.) | "
                  "augmented / Dataset ref (ori.) | augmented ori. below Jacobian | pos-only <= augmented |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for k, c in tab["checks"].items():
            lines.append(f"| {k} | {c['position_ratio_to_best_jacobian']:.2f} ({c['best_jacobian']}) | "
                         f"{c.get('position_ratio_to_non_augmented', float('nan')):.2f} | "
                         f"{c.get('orientation_ratio_to_non_augmented', float('nan')):.2f} | "
                         f"{c['orientation_below_jacobian']} | {c.get('position_only_not_worse')} |")
    return "\n".join(lines) + "\n"


def plane_coordinates(points_mm: np.ndarray, params: RobotParams = RobotParams()) -> np.ndarray:
    """(T, 3) mm -> (T, 2) mm in the drawing plane (u horizontal, w up), origin at the home tip."""
    origin, u, w = trajectories.drawing_plane(params)
    d = np.asarray(points_mm) - origin
    return np.stack([d @ u, d @ w], -1)


def fig2(evaluated: dict, references: list, speed_mm_s: float = FIG2_SPEED_MM_S,
         names=("augmented", "jacobian_hybrid")):
    """Fig. 2: xy tracking of R, O, B, T and the line at one speed: reference and each named controller."""
    import matplotlib.pyplot as plt

    refs = [r for r in references if r.speed_mm_s == speed_mm_s]
    fig, axes = plt.subplots(1, len(refs), figsize=(3.0 * len(refs), 4.0))
    axes = np.atleast_1d(axes)
    for ax, ref in zip(axes, refs):
        xy = plane_coordinates(ref.poses[:, :3])
        ax.plot(xy[:, 0], xy[:, 1], "k--", lw=1.2, label="reference")
        for name in names:
            if name not in evaluated:
                continue
            run = next(r for r in evaluated[name]["results"] if r.name == ref.name and r.speed_mm_s == speed_mm_s)
            txy = plane_coordinates(run.tip_mm)
            style = controller_style(name)
            ax.plot(txy[:, 0], txy[:, 1], lw=1.0, color=style["color"], label=f"{style['label']}: {run.position_mm:.1f} mm")
        ax.set_title(f"{ref.name} at {speed_mm_s:g} mm/s")
        ax.set_aspect("equal", adjustable="datalim")  # same box for every letter, the line included
        ax.set_xlabel("u (mm)")
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    axes[0].set_ylabel("w (mm)")
    fig.tight_layout()
    return fig


def stored_floor(out_dir) -> dict | None:
    """The oracle's summary from out_dir/oracle.json (`tdcr-lite oracle`, too costly for the main job), if there."""
    import json

    path = Path(out_dir) / "oracle.json"
    return json.loads(path.read_text())["runs"]["chosen"]["summary"] if path.is_file() else None


def stored_surrogate_mpc(out_dir) -> dict | None:
    """The surrogate MPC's summary from out_dir/surrogate_mpc.json (`tdcr-lite oracle`), if there."""
    import json

    path = Path(out_dir) / "surrogate_mpc.json"
    return json.loads(path.read_text())["chosen"]["summary"] if path.is_file() else None


def write(tab: dict, evaluated: dict, references: list, sweep: dict, training: dict, out_dir=None) -> dict:
    """Write figures/table1.{json,md}, figures/fig2_tracking.png and figures/jacobian_sweep.json."""
    import matplotlib.pyplot as plt

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    report = {**tab, "training": training, "jacobian_sweep_best": sweep["best"],
              "jacobian_sweep_best_position": sweep.get("best_position"),
              "command": "tdcr-lite reproduce", "policy_configs": {n: {"policy": asdict(s.policy), "train": asdict(s.train)}
                                                                  for n, s in config.SHIPPED.items()}}
    write_json(out / "table1.json", report, repeats=stored_repeats)
    write_json(out / "jacobian_sweep.json", sweep, repeats=stored_repeats)
    with atomic_write(out / "table1.md", "w") as f:  # from the stored numbers: kept when they repeat
        f.write("# Table I on the synthetic TDCR (`tdcr-lite reproduce`)\n\n"
                + markdown(read_json(out / "table1.json"), stored_floor(out), stored_surrogate_mpc(out)))
    fig = fig2(evaluated, references)
    save_figure(fig, out / "fig2_tracking.png", numbers=out / "table1.json")
    plt.close(fig)
    return report


def stage(out_dir=None, params: RobotParams = RobotParams()) -> dict:
    """Sweep the baseline, evaluate all controllers on the 15 trajectory-speed pairs, write Table I and Fig. 2."""
    from .jacobian_sweep import sweep_jacobian

    t0 = time.perf_counter()
    sweep = sweep_jacobian(params=params)
    sweep_s = time.perf_counter() - t0
    logger.info(f"  Jacobian sweep on {', '.join(sweep['tuning']['paths'])}: {time.perf_counter() - t0:.0f} s; best "
        + ", ".join(f"{m} K={b['gain_per_s']:g} damping {b['damping']:g} w_R {b['rotation_weight_mm_per_rad']:g}"
                    for m, b in sweep["best"].items()))
    references = trajectories.test_references(params)
    evaluated = evaluate(controllers(sweep, params), references, params)
    training = {name: training_record(artefacts.CHECKPOINTS[name]) for name in config.SHIPPED}
    tab = table(evaluated)
    report = write(tab, evaluated, references, sweep, training, out_dir)
    report["timings"] = {"jacobian_sweep_s": sweep_s, "evaluation_s": {n: e["seconds"] for n, e in evaluated.items()}}
    report["evaluated"] = evaluated  # for the stages that reuse these runs (not written)
    for k, c in tab["checks"].items():
        logger.info(f"  {k:>7s}: augmented / best Jacobian {c['position_ratio_to_best_jacobian']:.2f}, / non-augmented "
            f"{c.get('position_ratio_to_non_augmented', float('nan')):.2f}")
    return report
