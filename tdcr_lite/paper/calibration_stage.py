"""The robot's calibration figures (`tdcr-lite calibrate`) and Fig. 1's counterparts: does the synthetic TDCR have
the real robot's hysteresis, lag and path dependence, in the ranges TARGETS states? Writes
figures/calibration.{json,md} and the robot's figures."""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

from .. import __version__, calibration, plots
from ..atomic import atomic_write, read_json, save_figure, write_json
from ..evaluation import stored_repeats
from ..kinematics import home_config
from ..robot import RobotParams
from . import artefacts

# calibration number -> (lowest, highest, how the table shows it, the target as the table states it)
TARGETS = {
    "hysteresis_ratio": (0.05, 0.25, lambda v: f"{100 * v:.1f} % of tip travel", "5-25 %"),
    "lag_time_constant_s": (0.1, 1.0, lambda v: f"{v:.2f} s", "0.1-1 s"),
    "path_dependence_mm": (2.0, float("inf"), lambda v: f"{v:.1f} mm", ">= 2 mm"),
}


def stage(out_dir=None, params: RobotParams = RobotParams()) -> dict:
    """Measure the calibration figures, draw them, and write figures/calibration.{json,md} and PNGs."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    loop = calibration.hysteresis_loop(params)
    step = calibration.step_response(params)
    path = calibration.path_dependence(params)
    drift = calibration.session_drift(params)
    numbers = {
        "hysteresis_loop_width_mm": loop.width_mm,
        "hysteresis_tip_travel_mm": loop.travel_mm,
        "hysteresis_ratio": loop.ratio,
        "lag_time_constant_s": step.time_constant_s,
        "step_overshoot": step.overshoot,
        "path_dependence_mm": path.distance_mm,
        "session_spread_mm": drift["spread_mm"],
    }
    nominal = params.nominal_model()
    figures = {
        "robot_3d.png": plots.robot_3d(
            np.stack([home_config(), np.zeros(6)]), nominal.lengths_mm.numpy(), labels=["home", "straight"],
            workspace_mm=calibration.workspace_points(params, n=3000)),
        "hysteresis_loop.png": plots.hysteresis(loop),
        "step_response.png": plots.step_response(step),
        "path_dependence.png": plots.path_dependence(path),
        "session_drift.png": plots.session_drift(drift["tips_mm"]),
    }
    targets = {k: (lo, hi) for k, (lo, hi, _, _) in TARGETS.items()}
    report = {
        "numbers": numbers,
        "targets": {k: list(v) for k, v in targets.items()},
        "within_targets": {k: bool(lo <= numbers[k] <= hi) for k, (lo, hi) in targets.items()},
        "robot_params": params.to_dict(),
        "tdcr_lite_version": __version__,
        "command": "tdcr-lite calibrate",
    }
    write_json(out / "calibration.json", report, repeats=stored_repeats)
    numbers = read_json(out / "calibration.json")["numbers"]  # the table from the stored numbers
    for name, fig in figures.items():
        save_figure(fig, out / name, numbers=out / "calibration.json")
        plt.close(fig)
    lines = ["| quantity | measured | target |", "| --- | --- | --- |"]
    for k, (_, _, shown, target) in TARGETS.items():
        lines.append(f"| {k} | {shown(numbers[k])} | {target} |")
    lines.append(f"| hysteresis loop width | {numbers['hysteresis_loop_width_mm']:.1f} mm of {numbers['hysteresis_tip_travel_mm']:.0f} mm travel | |")
    lines.append(f"| step overshoot | {100 * numbers['step_overshoot']:.1f} % | |")
    lines.append(f"| tip spread across 8 sessions, same motor lengths | {numbers['session_spread_mm']:.1f} mm rms | |")
    with atomic_write(out / "calibration.md", "w") as f:
        f.write("# Calibration of the synthetic TDCR (`tdcr-lite calibrate`)\n\n" + "\n".join(lines) + "\n")
    return report


def fig1(out_dir=None, params: RobotParams = RobotParams()) -> None:
    """Fig. 1 counterparts: the synthetic robot drawn at home and the training pipeline as a diagram."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nominal = params.nominal_model()
    fig = plots.robot_3d(np.stack([home_config()]), nominal.lengths_mm.numpy(), labels=["home"],
                         workspace_mm=calibration.workspace_points(params, n=2000))
    out_dir = Path(out_dir or artefacts.path(artefacts.FIGURES))
    save_figure(fig, out_dir / "fig1_robot.png", numbers=out_dir / "calibration.json")  # the robot's parameters
    plt.close(fig)
    fig = plots.pipeline_diagram()
    save_figure(fig, out_dir / "fig1_pipeline.png", numbers=out_dir / "calibration.json")  # none of its own
    plt.close(fig)
