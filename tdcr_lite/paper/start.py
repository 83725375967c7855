"""The start of a run: how long each controller needs to reach and hold the first reference pose (what sets
`evaluation.HOLD_S`, the hold every Table I run begins with), and how each recovers from a start 20 mm off.

- Hold profile: after the usual pre-positioning, the controller holds the first pose of each test letter for
  PROFILE_S; the mean position error over the letters, per step. Its settling time is the first time after which
  the error stays within max(SETTLE_BAND_MM, 10 %) of its mean over the last second.
- Offset start: the controller reaches and holds a point OFFSET_MM off the letter's first point (in the drawing
  plane, same orientation) for HOLD_S, then the reference starts on the letter: the mean position error over the
  first RECOVERY_S of tracking.
Both on the robot, every controller with the same pre-positioning and duration.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from .. import trajectories
from ..atomic import save_figure, write_json
from ..evaluation import HOLD_S, stored_repeats, track_many
from ..plots import controller_style
from ..robot import RobotParams
from . import artefacts

logger = logging.getLogger(__name__)

PROFILE_S = 16.0  # s, the hold measured (twice HOLD_S)
SETTLE_BAND_MM = 1.0  # mm, settled: within max(this, 10 %) of the final error
OFFSET_MM = 20.0  # mm, the offset start
RECOVERY_S = 2.0  # s, the window the offset start is scored over


def first_points(speed_mm_s: float = trajectories.SPEEDS_MM_S[0], params: RobotParams = RobotParams()) -> list:
    """The test letters at one speed (their first poses do not depend on it)."""
    return [trajectories.letter(n, speed_mm_s, params) for n in trajectories.LETTERS]


def held(reference: trajectories.Reference, seconds: float, dt_s: float) -> trajectories.Reference:
    """A reference that holds its first pose for `seconds`."""
    n = int(round(seconds / dt_s)) + 1
    return dataclasses.replace(reference, name=f"hold {reference.name}", poses=np.repeat(reference.poses[:1], n, 0))


def hold_profile(controller, references: list, params: RobotParams = RobotParams(), seconds: float = PROFILE_S) -> np.ndarray:
    """Mean position error (T,) mm over the references' first poses, per step of a hold of `seconds` that starts
    right after the pre-positioning."""
    runs = track_many(controller, [held(r, seconds, params.dt_s) for r in references], params, settle_s=0.0)
    return np.mean([np.linalg.norm(run.tip_mm - r.poses[0, :3], axis=1) for run, r in zip(runs, references)], 0)


def settling_time(profile: np.ndarray, dt_s: float) -> float:
    """s after which the error (T,) stays within max(SETTLE_BAND_MM, 10 %) of its mean over the last second."""
    final = float(profile[-int(round(1.0 / dt_s)):].mean())
    outside = np.flatnonzero(np.abs(profile - final) > max(SETTLE_BAND_MM, 0.1 * final))
    return 0.0 if outside.size == 0 else float((outside[-1] + 1) * dt_s)


def started_off(reference: trajectories.Reference, offset_mm: float, params: RobotParams = RobotParams()):
    """The reference with a first pose offset_mm off its start (diagonally in the drawing plane, same orientation):
    the controller reaches and holds that, then the reference jumps onto the letter."""
    _, u, w = trajectories.drawing_plane(params)
    first = reference.poses[:1].copy()
    first[0, :3] += offset_mm * (u + w) / np.sqrt(2)
    return dataclasses.replace(reference, poses=np.concatenate([first, reference.poses]))


def offset_recovery(controller, references: list, params: RobotParams = RobotParams(),
                    offset_mm: float = OFFSET_MM) -> list:
    """Mean position error (mm) over the first RECOVERY_S of tracking after a hold offset_mm off, per reference."""
    runs = track_many(controller, [started_off(r, offset_mm, params) for r in references], params)
    n = int(round(RECOVERY_S / params.dt_s))
    return [float(np.linalg.norm(run.tip_mm[:n] - r.poses[1:n + 1, :3], axis=1).mean()) for run, r in zip(runs, references)]


def stage(controllers_: dict, out_dir=None, params: RobotParams = RobotParams()) -> dict:
    """Hold profiles, settling times and offset recoveries of the controllers; figures/start.{json,png}."""
    import matplotlib.pyplot as plt

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    refs = first_points(params=params)
    recover_refs = [trajectories.letter(n, v, params) for v in (trajectories.SPEEDS_MM_S[0], trajectories.SPEEDS_MM_S[-1])
                    for n in ("O", "line")]
    report = {"hold_s": HOLD_S, "profile_s": PROFILE_S, "settle_band_mm": SETTLE_BAND_MM, "offset_mm": OFFSET_MM,
              "recovery_s": RECOVERY_S, "controllers": {}, "command": "tdcr-lite reproduce"}
    fig, (ax_hold, ax_rec) = plt.subplots(1, 2, figsize=(11, 5))
    t = None
    for name, ctrl in controllers_.items():
        profile = hold_profile(ctrl, refs, params)
        recovery = offset_recovery(ctrl, recover_refs, params)
        t = np.arange(1, len(profile) + 1) * params.dt_s
        settle = settling_time(profile, params.dt_s)
        report["controllers"][name] = {
            "settling_s": settle, "final_error_mm": float(profile[-int(round(1.0 / params.dt_s)):].mean()),
            "error_at_hold_s_mm": float(profile[int(round(HOLD_S / params.dt_s)) - 1]),
            "closest_mm": float(profile.min()), "closest_at_s": float(t[int(np.argmin(profile))]),
            "offset_recovery_mm": {f"{r.name}@{r.speed_mm_s:g}": e for r, e in zip(recover_refs, recovery)},
            "offset_recovery_mean_mm": float(np.mean(recovery))}
        style = controller_style(name)
        ax_hold.plot(t, profile, lw=1.2, color=style["color"], label=f"{style['label']} (settled {settle:.1f} s)")
        ax_rec.bar(style["label"], np.mean(recovery), color=style["color"])
        logger.info(f"  {name:22s} settles in {settle:4.1f} s to {report['controllers'][name]['final_error_mm']:.1f} mm; "
            f"offset start: {np.mean(recovery):.1f} mm over the first {RECOVERY_S:g} s")
    report["all_settled_within_hold"] = all(c["settling_s"] <= HOLD_S for c in report["controllers"].values())
    ax_hold.axvline(HOLD_S, color="k", ls=":", lw=1, label=f"hold before tracking ({HOLD_S:g} s)")
    ax_hold.set(xlabel="time after pre-positioning (s)", ylabel="position error (mm)", yscale="log",
                title="Reaching and holding the first reference pose")
    ax_hold.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)  # below: not over the data
    ax_rec.set(ylabel=f"mean error over the first {RECOVERY_S:g} s (mm)",
               title=f"Tracking after a hold {OFFSET_MM:g} mm off the start")
    ax_rec.tick_params(axis="x", labelrotation=30, labelsize=8)
    fig.tight_layout()
    write_json(out / "start.json", report, repeats=stored_repeats)
    save_figure(fig, out / "start.png", numbers=out / "start.json")
    plt.close(fig)
    return report
