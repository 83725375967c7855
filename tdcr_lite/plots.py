"""Figures of the robot and its calibration. Each function takes computed results and returns a Figure;
nothing here simulates (the numbers come from `calibration`), so every figure can be redrawn from stored data.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import torch

from .calibration import first_order_lag
from .kinematics import N_SECTIONS, backbone_points

SECTION_COLOURS = ("tab:blue", "tab:orange", "tab:green")
CONTROLLER_STYLES = {  # one label (Table I's name) and one colour per controller in every figure
    "augmented": ("Ours (w/ augmentation)", "tab:red"),
    "non_augmented": ("Dataset Ref (w/o aug.)", "tab:blue"),
    "jacobian_hybrid": ("Jacobian-based (hybrid)", "tab:green"),
    "jacobian_feedback": ("Jacobian feedback-only", "tab:olive"),
    "jacobian_feedforward": ("Jacobian feedforward-only", "tab:cyan"),
    "jacobian_hybrid_position": ("Jacobian (hybrid), tuned for position", "darkgreen"),
    "jacobian_feedback_position": ("Jacobian feedback-only, tuned for position", "yellowgreen"),
    "jacobian_per_speed": ("Jacobian, swept at each speed", "seagreen"),
    "jacobian_per_speed_position": ("Jacobian, swept at each speed for position", "mediumseagreen"),
    "position_only": ("Ours (pos-only)", "tab:purple"),
    "measured_ref": ("Measured future poses (w/o aug.)", "tab:brown"),
    "augmented_relative": ("Ours, references relative to the pose", "tab:pink"),
    "non_augmented_relative": ("Dataset Ref, relative references", "tab:gray"),
}


def controller_style(name: str) -> dict:
    """{label, color} of a controller for a plot call (an unknown name: its own name, the colour cycle's next)."""
    label, colour = CONTROLLER_STYLES.get(name, (name, None))
    return {"label": label, "color": colour}


def robot_3d(configs, lengths_mm, labels=None, workspace_mm=None, points_per_section: int = 20):
    """3-D view of one or more robot shapes. configs: (K, 6) rad; workspace_mm: optional (M, 3) tip cloud."""
    configs = torch.as_tensor(np.asarray(configs, dtype=np.float64)).reshape(-1, 2 * N_SECTIONS)
    pts = backbone_points(configs, torch.as_tensor(np.asarray(lengths_mm, dtype=np.float64)), points_per_section).numpy()
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    if workspace_mm is not None:
        w = np.asarray(workspace_mm)
        ax.scatter(w[:, 0], w[:, 1], w[:, 2], s=2, alpha=0.3, color="grey", label="reachable tips")
    for k, p in enumerate(pts):
        for s in range(N_SECTIONS):
            seg = p[s * points_per_section: (s + 1) * points_per_section + 1]
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=SECTION_COLOURS[s], lw=3 if k == 0 else 1.5,
                    label=f"section {s + 1}" if k == 0 else None)
        ax.scatter(*p[-1], color="k", s=15)
        if labels is not None:
            ax.text(*p[-1], f" {labels[k]}")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_box_aspect((1, 1, 1))
    lim = 450
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(0, 2 * lim)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def hysteresis(loop):
    """Tip x, y, z against the sweep parameter over the last cycle of a `calibration.HysteresisLoop`."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, name in enumerate("xyz"):
        axes[0].plot(loop.sweep, loop.tip_mm[:, k], label=name)
    axes[0].set_xlabel("sweep s (motor lengths = s * home lengths)")
    axes[0].set_ylabel("tip position (mm)")
    axes[0].legend()
    axes[0].set_title(f"period {loop.period_s:.0f} s")
    axes[1].plot(loop.grid_s, loop.branch_gap_mm)
    axes[1].set_xlabel("sweep s")
    axes[1].set_ylabel("distance between rising and falling branch (mm)")
    axes[1].set_title(f"loop width {loop.width_mm:.1f} mm = {100 * loop.ratio:.1f} % of {loop.travel_mm:.0f} mm travel")
    fig.tight_layout()
    return fig


def step_response(step):
    """Motor and tip progress of a `calibration.StepResponse`, with the fitted first-order lag."""
    dt = step.time_s[1] - step.time_s[0]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(step.time_s, step.motor_progress, label="motor (commanded step)")
    ax.plot(step.time_s, step.tip_progress, label="tip (noise-free)")
    ax.plot(step.time_s, first_order_lag(step.motor_progress, np.exp(-dt / step.time_constant_s)), "--",
            label=f"first-order fit, tau = {step.time_constant_s:.2f} s")
    ax.set_xlabel("time since the step (s)")
    ax.set_ylabel("progress (0 = before, 1 = settled)")
    ax.set_xlim(0, min(step.time_s[-1], 5))
    ax.legend()
    fig.tight_layout()
    return fig


def path_dependence(result):
    """Two tip paths (x-z) that end at the same motor lengths, from a `calibration.PathDependence`."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for tr, name in zip(result.traces, ("detour +", "detour -")):
        ax.plot(tr[:, 0], tr[:, 2], label=name)
    ax.scatter(*result.tip_a_mm[[0, 2]], color="tab:blue", zorder=3)
    ax.scatter(*result.tip_b_mm[[0, 2]], color="tab:orange", zorder=3)
    ax.set_xlabel("tip x (mm)")
    ax.set_ylabel("tip z (mm)")
    ax.set_title(f"same motor lengths, {result.distance_mm:.1f} mm apart")
    ax.legend()
    fig.tight_layout()
    return fig


def session_drift(tips_mm):
    """Where the tip ends for the same motor lengths in different sessions (x-y)."""
    tips = np.asarray(tips_mm)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.scatter(tips[:, 0], tips[:, 1])
    for k, t in enumerate(tips):
        ax.annotate(str(k), t[:2])
    ax.set_xlabel("tip x (mm)")
    ax.set_ylabel("tip y (mm)")
    ax.set_title("same motor lengths, one point per session")
    ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    return fig


def dataset_overview(dataset, session_id=None, seconds: float = 20.0):
    """Motor lengths, commands and tip position over the first seconds of one session."""
    sid = dataset.session_ids[0] if session_id is None else session_id
    rows = dataset.rows(sid)
    n = min(rows.stop - rows.start, int(seconds / dataset.dt_s))
    t = np.arange(n) * dataset.dt_s
    obs, act = dataset.obs[rows][:n], dataset.action[rows][:n]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    motors = [f"motor {j + 1}" for j in range(9)]  # tendons 1-3: section 1, 4-6: section 2, 7-9: section 3
    axes[0].plot(t, obs[:, :9], label=motors)
    axes[0].set_ylabel("motor l (mm)")
    axes[1].plot(t, act)  # the same colour per motor as above
    axes[1].set_ylabel("command a (mm/s)")
    axes[2].plot(t, obs[:, 18:21], label=["tip x", "tip y", "tip z"])
    axes[2].set_ylabel("tip position (mm)")
    axes[2].set_xlabel("time (s)")
    for ax in (axes[0], axes[2]):  # outside the axes, on the right: the same motor colours in the two top panels
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[0].set_title(f"session {sid}")
    fig.tight_layout()
    return fig


def horizon_curves(curves: dict):
    """Position and orientation error versus prediction horizon, one line per model (from prediction.horizon_errors)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name, c in curves.items():
        t = np.asarray(c["horizon_steps"]) * 0.02
        axes[0].plot(t, c["position_mm"], label=name)
        axes[1].plot(t, c["orientation_deg"], label=name)
    axes[0].set_ylabel("mean position error (mm)")
    axes[1].set_ylabel("mean orientation error (deg)")
    for ax in axes:
        ax.set_xlabel("prediction horizon (s)")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    return fig


def long_run(runs: dict, seconds: float = 75.0):
    """Tip x and the position error over a long free-running prediction, one line per model."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    first = next(iter(runs.values()))
    t = np.arange(len(first["true_pose"])) * 0.02
    axes[0].plot(t, first["true_pose"][:, 0], "k", lw=2, label="robot (true)")
    for name, r in runs.items():
        axes[0].plot(t, r["pred_pose"][:, 0], lw=1, label=name)
        axes[1].plot(t, r["position_mm"], lw=1, label=name)
    axes[0].set_ylabel("tip x (mm)")
    axes[1].set_ylabel("position error (mm)")
    axes[1].set_xlabel("time since the last real observation (s)")
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=8, ncol=3)
    fig.tight_layout()
    return fig


PIPELINE_BOXES = {  # key -> (label naming the module behind it, centre in axes units)
    "robot": ("synthetic TDCR\n(robot.py)", (0.15, 0.75)),
    "data": ("logged sessions\n(collect.py, data.py)", (0.5, 0.75)),
    "surrogate": ("surrogate, eq. (1)\n(train_surrogate.py)", (0.85, 0.75)),
    "augmentation": ("reference augmentation\nsection III (augmentation.py)", (0.5, 0.25)),
    "training": ("BPTT policy training\neq. (7)-(10) (train_policy.py)", (0.85, 0.25)),
    "deployment": ("deployment on the\nsynthetic TDCR (evaluation.py)", (1.2, 0.25)),
}
PIPELINE_STAGES = (("robot", "data"), ("data", "surrogate"), ("surrogate", "training"), ("augmentation", "training"),
                   ("training", "deployment"))


def pipeline_diagram():
    """Fig. 1 (right): the training pipeline as boxes and arrows, each box naming the module behind it."""
    boxes = {key: centre for key, (_, centre) in PIPELINE_BOXES.items()}
    fig, ax = plt.subplots(figsize=(10, 3.4))
    ax.set_axis_off()
    ax.set_xlim(0.0, 1.35)
    ax.set_ylim(0.0, 1.0)
    artists = {key: ax.text(x, y, text, ha="center", va="center", fontsize=8,
                            bbox={"boxstyle": "round,pad=0.5", "fc": "whitesmoke", "ec": "0.3"})
               for key, (text, (x, y)) in PIPELINE_BOXES.items()}
    fig.canvas.draw()  # measure the boxes so the arrows run edge to edge
    to_data = ax.transData.inverted()
    half = {}
    for key, artist in artists.items():
        (x0, y0), (x1, y1) = to_data.transform(artist.get_bbox_patch().get_window_extent())
        half[key] = ((x1 - x0) / 2, (y1 - y0) / 2)
    for a, b in PIPELINE_STAGES:
        (x0, y0), (x1, y1) = boxes[a], boxes[b]
        dx, dy = np.sign(x1 - x0), np.sign(y1 - y0)  # arrows are horizontal or vertical
        ax.annotate("", (x1 - dx * half[b][0], y1 - dy * half[b][1]), (x0 + dx * half[a][0], y0 + dy * half[a][1]),
                    arrowprops={"arrowstyle": "->", "lw": 1.2, "shrinkA": 2, "shrinkB": 2})
    return fig


def setpoint_hold(holds: dict, start_mm, step_mm, step_at_s: float, tail_s: float):
    """Tip displacement from the first setpoint start_mm (3,) along the step step_mm (3,) (mm) over time for each
    {label: setpoint_hold result}: the Jacobian baseline at rising gains against the learned policies; the legend
    gives each one's motion over the last tail_s (s)."""
    start_mm, step_mm = np.asarray(start_mm, dtype=float), np.asarray(step_mm, dtype=float)
    unit = step_mm / np.linalg.norm(step_mm)
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, hold in holds.items():
        ax.plot(hold["time_s"], (hold["tip_mm"] - start_mm) @ unit, lw=1.0,
                label=f"{label}: last {tail_s:g} s {hold['tail_peak_to_peak_mm']:.1f} mm peak to peak, "
                      f"{hold['tail_speed_rms_mm_s']:.1f} mm/s rms")
    t = next(iter(holds.values()))["time_s"]
    ax.plot(t, np.where(t >= step_at_s, np.linalg.norm(step_mm), 0.0), "k--", lw=1.2, label="setpoint")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tip along the step (mm)")
    ax.set_title("Holding a setpoint after a step, on the robot")
    ax.legend(fontsize=9)
    fig.tight_layout()
    return fig
