"""Self-excited oscillation: the Jacobian baseline at rising gains, and the policies, holding a setpoint step.

The paper's Jacobian controller "exhibits significant deviations and oscillatory behaviors" (Fig. 2). After a step
of the setpoint (`trajectories.setpoint_step`) the reference stands still; over the last tail_s seconds, the tip's
peak-to-peak excursion (largest over x, y, z, mm) and its rms speed (mm/s) measure how much the controller keeps
it moving by itself (`setpoint_hold`). Every run is on the robot.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from .. import trajectories
from ..atomic import save_figure, write_json
from ..evaluation import EVAL_SEED, stored_repeats, track_many
from ..jacobian import JacobianConfig, JacobianController
from ..robot import RobotParams
from ..trajectories import Reference
from . import artefacts
from .table1 import ROW_LABELS, controllers
from .jacobian_sweep import jacobian_config

logger = logging.getLogger(__name__)

HOLD_TAIL_S = 4.0  # s: the end of a setpoint hold that is measured, well after the step has settled
HOLD_SETTLE_S = 5.0  # s: settle on the first setpoint before the run, longer than for a letter so the step starts at rest
OSCILLATION_GAINS = (2.0, 5.0, 10.0, 20.0)  # K, 1/s: from below to the top of the swept range


HOLD_TRACES = ("time_s", "tip_mm")  # the per-step arrays of a setpoint_hold result; the rest are its numbers


def step_of(reference: Reference, dt_s: float) -> tuple[np.ndarray, float]:
    """A setpoint step's displacement (3,) mm and the time (s) it starts at."""
    moved = np.linalg.norm(reference.poses[:, :3] - reference.poses[0, :3], axis=1) > 0
    return reference.poses[-1, :3] - reference.poses[0, :3], float(np.argmax(moved) * dt_s)


def hold_figure(holds: dict, reference: Reference, dt_s: float, tail_s: float = HOLD_TAIL_S):
    """The tip along the step's direction over time for each {label: setpoint_hold result}, the tail shaded."""
    from .. import plots

    step, step_at_s = step_of(reference, dt_s)
    return plots.setpoint_hold(holds, reference.poses[0, :3], step, step_at_s, tail_s)


def setpoint_holds(controller, reference: Reference, runs: int = 1, params: RobotParams = RobotParams(),
                   tail_s: float = HOLD_TAIL_S, settle_s: float = HOLD_SETTLE_S, session_id=0,
                   seed=EVAL_SEED) -> list:
    """`setpoint_hold` for `runs` copies of the reference in one batch (`track_many`): one result per run, e.g.
    for a JacobianController holding one configuration per run, or one session id per run."""
    n_tail = int(round(tail_s / params.dt_s))
    target = np.asarray(reference.poses[1:, :3])
    if n_tail < 2 or n_tail >= len(target) or np.ptp(target[-n_tail:], axis=0).max() > 0:
        raise ValueError(f"setpoint_hold: the reference {reference.name!r} must stand still over the last "
                         f"tail_s = {tail_s} s of its {len(target) * params.dt_s:.1f} s")
    out = []
    for r in track_many(controller, [reference] * runs, params, session_id, seed, settle_s):
        tail = r.tip_mm[-n_tail:]
        speed = np.linalg.norm(np.diff(tail, axis=0), axis=1) / params.dt_s
        out.append({"tail_peak_to_peak_mm": float(np.ptp(tail, axis=0).max()),
                    "tail_speed_rms_mm_s": float(np.sqrt(np.mean(speed ** 2))),
                    "tail_error_mm": float(np.linalg.norm(tail - target[-n_tail:], axis=1).mean()),
                    "orientation_deg": r.orientation_deg,
                    "time_s": np.arange(1, len(r.tip_mm) + 1) * params.dt_s, "tip_mm": r.tip_mm})
    return out


def setpoint_hold(controller, reference: Reference, params: RobotParams = RobotParams(), tail_s: float = HOLD_TAIL_S,
                  settle_s: float = HOLD_SETTLE_S, session_id: int = 0, seed: int = EVAL_SEED) -> dict:
    """Track a setpoint step (`trajectories.setpoint_step`) on the robot after settle_s (s) on its first point;
    measure the last tail_s seconds, where the reference stands still. Returns {'tail_peak_to_peak_mm',
    'tail_speed_rms_mm_s', 'tail_error_mm' (mean distance to the setpoint, mm), 'orientation_deg' (whole run),
    'time_s' (T,), 'tip_mm' (T, 3)}."""
    return setpoint_holds(controller, reference, 1, params, tail_s, settle_s, session_id, seed)[0]


def oscillation_sweep(gains=OSCILLATION_GAINS, modes=(("feedback", 0.3, 100.0), ("hybrid", 0.1, 100.0)),
                      params: RobotParams = RobotParams(), reference: Reference | None = None,
                      session_id: int = 0) -> list:
    """The Jacobian baseline holding a setpoint step at rising gains: one `setpoint_hold` result per (mode,
    damping, rotation weight mm/rad) in modes and gain (1/s) in gains, on evaluation session session_id, with 'mode', 'damping' and
    'gain_per_s' added (`hold_numbers` drops its traces). All runs in one batch."""
    reference = trajectories.setpoint_step(params=params) if reference is None else reference
    configs = [JacobianConfig(mode=mode, gain_per_s=gain, damping=damping, rotation_weight_mm_per_rad=w)
               for mode, damping, w in modes for gain in gains]
    holds = setpoint_holds(JacobianController(configs, params), reference, len(configs), params,
                           session_id=session_id)
    return [{"mode": c.mode, "damping": c.damping, "gain_per_s": c.gain_per_s, **h} for c, h in zip(configs, holds)]


def hold_numbers(hold: dict) -> dict:
    """A setpoint_hold result (or oscillation_sweep row) without its per-step traces: what is stored in JSON."""
    return {k: v for k, v in hold.items() if k not in HOLD_TRACES}



def oscillation_stage(best: dict, out_dir=None, params: RobotParams = RobotParams()) -> dict:
    """The Jacobian baseline at rising gains, at each variant's swept damping, and the augmented and
    non-augmented policies, holding a setpoint step on the robot (`setpoint_hold`). best: the swept best row per
    Jacobian mode (`jacobian_sweep.sweep_jacobian(...)["best"]`). Writes figures/setpoint_hold.{json,png}."""
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir or artefacts.path(artefacts.FIGURES))
    t0 = time.perf_counter()
    reference = trajectories.setpoint_step(params=params)
    modes = tuple((m, best[m]["damping"], jacobian_config(best[m]).rotation_weight_mm_per_rad)
                  for m in ("feedback", "hybrid"))
    runs = oscillation_sweep(OSCILLATION_GAINS, modes, params, reference)
    # the figure: feedback-only at the lowest and the highest gain of the sweep, then the policies
    holds = {f"Jacobian feedback-only, K = {r['gain_per_s']:g} /s": r for r in runs
             if r["mode"] == "feedback" and r["gain_per_s"] in (OSCILLATION_GAINS[0], OSCILLATION_GAINS[-1])}
    policies = controllers({"best": best}, params, names=("augmented", "non_augmented"), jacobian_modes=())
    for name, ctrl in policies.items():
        holds[ROW_LABELS[name]] = hold = {"mode": name, **setpoint_hold(ctrl, reference, params)}
        runs.append(hold)
    rows = [hold_numbers(r) for r in runs]
    for r in rows:
        logger.info(f"  setpoint hold {r['mode']:>13s} {'K = %4g /s' % r['gain_per_s'] if 'gain_per_s' in r else '':>10s}: "
            f"last {HOLD_TAIL_S:g} s {r['tail_peak_to_peak_mm']:5.1f} mm peak to peak, {r['tail_speed_rms_mm_s']:5.1f} mm/s rms, "
            f"{r['tail_error_mm']:4.1f} mm from the setpoint")
    step, step_at_s = step_of(reference, params.dt_s)
    report = {"rows": rows, "step_mm": step.tolist(), "step_at_s": step_at_s, "reference": reference.name,
              "tail_s": HOLD_TAIL_S, "command": "tdcr-lite setpoint-hold (a stage of tdcr-lite reproduce)"}
    write_json(Path(out_dir) / "setpoint_hold.json", report, repeats=stored_repeats)
    fig = hold_figure(holds, reference, params.dt_s)
    save_figure(fig, Path(out_dir) / "setpoint_hold.png", numbers=Path(out_dir) / "setpoint_hold.json")
    plt.close(fig)
    report["timings"] = {"seconds": time.perf_counter() - t0}  # in the run record, not the figures
    return report
