"""Fig. 3-5: the rollout horizon N_p, the look-ahead N_r, and how well the surrogate predicts robot errors.

Fig. 4 and Fig. 5 train one policy per N_r or N_p value and measure each on the robot. The sweeps vary the
augmented configuration at N_p = 100 (`config.SHIPPED_HORIZON`: its alpha, one-seed tuning's), at which they were
run; Fig. 4 at that N_p, BASE_N_P, and Fig. 5's N_p = 250 point is N_p = 250 at that alpha, not the seed study's
N_p = 250 arm (whose alpha was chosen again over seeds there, `config.PAPER_HORIZON`).
Fig. 3 takes every policy at hand (the sweeps and the shipped ones) and compares its error measured with the
surrogate as the plant (`evaluation.track_many_on_surrogate`) against its error on the robot (`evaluation.track_many`): if
the model ranks policies the way the robot does, it can be used to select them offline.
"""
from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import trajectories
from ..evaluation import repeats, track_many, track_many_on_surrogate
from ..deployment import load_controller
from . import artefacts, config, registry
from .config import N_P_VALUES, N_R_VALUES
from .training import shipped_surrogate

logger = logging.getLogger(__name__)

SWEEP_LETTERS = trajectories.LETTERS  # evaluated at one speed
SWEEP_SPEED_MM_S = 38.0
BASE_N_P = config.SHIPPED_HORIZON.steps  # N_p of the N_r sweep, steps
BASE_N_R = config.SHIPPED["augmented"].policy.lookahead
# The sweep policies with a short look-ahead have chaotic closed loops: run on torch's native and portable kernels
# (`python benchmarks/cross_kernel.py`), float64 rounding grows to CHAOTIC_SPREAD (relative, per run: nr1 on O with
# the surrogate as the plant; 0.6 % on the robot), and with them Fig. 3's fit (its intercept 0.34 %) and Fig. 4's
# first points. The long-horizon points' run on the line is as sensitive to its reference: the letters' IK with
# its Jacobian computed analytically instead of by autograd moves the reference by at most 1e-11 mm and np250 on
# the line by 0.9 % on the robot (np200 by 0.16 % with the surrogate as the plant; across the kernel paths np250 on
# the line differs by 6e-6 relative), and with them Fig. 5's last points and N_p = 50's multiple of the worst
# N_p >= 150. Every other number repeats to `evaluation.CROSS_KERNEL_SPREAD_MM`.
CHAOTIC_N_R = (1, 10, 25)
CHAOTIC_N_P = (200, 250)
CHAOTIC_SPREAD = 0.02
CHAOTIC_RELATIVE = 2.5 * CHAOTIC_SPREAD  # what a rerun of those numbers must repeat to


def chaotic(key_path: tuple) -> bool:
    """Whether a number of sweeps.json or results.json (by its key path) comes from a chaotic closed loop."""
    head, rest = key_path[0], key_path[1:2]
    if head == "evaluated":
        return bool(rest) and rest[0] in {f"nr{n}" for n in CHAOTIC_N_R} | {f"np{n}" for n in CHAOTIC_N_P}
    if head in ("n_r_curve_mm", "n_r_curve_on_surrogate_mm", "fig4_n_r_mm"):
        return bool(rest) and rest[0] in {str(n) for n in CHAOTIC_N_R}
    if head in ("n_p_curve_mm", "n_p_curve_on_surrogate_mm", "fig5_n_p_mm"):
        return bool(rest) and rest[0] in {str(n) for n in CHAOTIC_N_P}
    return head in ("fig3", "np50_over_worst_np_ge150")


def stored_repeats(key_path: tuple, stored: float, live: float) -> bool:
    """`evaluation.repeats` for sweeps.json and results.json, as `atomic.write_json` calls it: a chaotic number
    (`chaotic`) repeats within CHAOTIC_RELATIVE."""
    return repeats(stored, live, CHAOTIC_RELATIVE if chaotic(key_path) else 0.0)


def sweep_configs() -> dict:
    """{name: (checkpoint path, PolicyConfig, PolicyTrainConfig)} for every point of Fig. 4 ("nr<N_r>") and Fig. 5
    ("np<N_p>"): the augmented configuration at N_p = 100 (`config.SHIPPED_HORIZON`) with one of the two changed. A
    point that is a shipped configuration is that checkpoint (`registry.checkpoint`), and the N_r sweep's base
    point is the N_p sweep's point at BASE_N_P (one policy, named once)."""
    out = {}
    base_p, base_t = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train  # N_p = BASE_N_P
    for n_p in N_P_VALUES:
        cfg = replace(base_t, horizon_steps=n_p)
        out[f"np{n_p}"] = (registry.checkpoint(base_p, cfg), base_p, cfg)
    for n_r in N_R_VALUES:
        if n_r == BASE_N_R and f"np{BASE_N_P}" in out:
            continue  # the N_p sweep's point at BASE_N_P
        pcfg = replace(base_p, lookahead=n_r)
        out[f"nr{n_r}"] = (registry.checkpoint(pcfg, base_t), pcfg, base_t)
    return out


def point_name(axis: str, value: int) -> str:
    """The policy behind one point of Fig. 4 ('nr') or Fig. 5 ('np'): a sweep policy, or "augmented" where the
    point's checkpoint is the shipped augmented policy's."""
    name = f"np{BASE_N_P}" if axis == "nr" and value == BASE_N_R else f"{axis}{value}"
    path = sweep_configs().get(name, (None,))[0]
    return "augmented" if path == artefacts.CHECKPOINTS["augmented"] else name


def evaluate_policies(paths: dict, references: list | None = None) -> dict:
    """Each policy on the robot and on the surrogate along the same references.

    Returns {name: {'robot_mm': [...], 'surrogate_mm': [...], 'trajectories': [...], 'robot_mean_mm',
    'surrogate_mean_mm', 'seconds'}} (position errors, mm)."""
    model = shipped_surrogate()
    references = references or [trajectories.letter(n, SWEEP_SPEED_MM_S) for n in SWEEP_LETTERS]
    out = {}
    for name, path in paths.items():
        t0 = time.perf_counter()
        ctrl = load_controller(artefacts.path(path), model)
        robot = [r.position_mm for r in track_many(ctrl, references)]
        model_err = [r.position_mm for r in track_many_on_surrogate(ctrl, references, model)]
        out[name] = {"trajectories": [f"{r.name}@{r.speed_mm_s:g}" for r in references], "robot_mm": robot,
                     "surrogate_mm": model_err, "robot_mean_mm": float(np.mean(robot)),
                     "surrogate_mean_mm": float(np.mean(model_err)), "seconds": time.perf_counter() - t0}
        logger.info(f"  {name:16s} robot {out[name]['robot_mean_mm']:6.1f} mm, surrogate {out[name]['surrogate_mean_mm']:6.1f} mm")
    return out


def _points(evaluated: dict) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 3's points: (surrogate-measured, robot-measured) mean position error per policy, mm."""
    return (np.array([e["surrogate_mean_mm"] for e in evaluated.values()]),
            np.array([e["robot_mean_mm"] for e in evaluated.values()]))


DIVERGED_MM = 100.0  # a policy whose mean error on the robot is above this does not track (Fig. 3's outliers)


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (no ties among mean errors)."""
    return float(np.corrcoef(np.argsort(np.argsort(x)), np.argsort(np.argsort(y)))[0, 1])


def correlation(evaluated: dict) -> dict:
    """Fig. 3 numbers over the policies: the least-squares line robot = slope * surrogate + intercept, Pearson r
    and Spearman's rank r; the line in the paper's orientation (surrogate = surrogate_slope * robot + ...); and r
    again without the policies that do not track (robot error above DIVERGED_MM), which alone can make r large."""
    x, y = _points(evaluated)
    if len(x) < 3:
        raise ValueError(f"correlation: need at least 3 policies, got {len(x)}")
    slope, intercept = np.polyfit(x, y, 1)
    paper_slope, paper_intercept = np.polyfit(y, x, 1)
    tracking = y <= DIVERGED_MM
    out = {"slope": float(slope), "intercept_mm": float(intercept), "pearson_r": float(np.corrcoef(x, y)[0, 1]),
           "spearman_r": _spearman(x, y), "n_policies": len(x), "surrogate_slope": float(paper_slope),
           "surrogate_intercept_mm": float(paper_intercept), "diverged_above_mm": DIVERGED_MM,
           "n_diverged": int((~tracking).sum())}
    if tracking.sum() >= 3:
        out["pearson_r_tracking"] = float(np.corrcoef(x[tracking], y[tracking])[0, 1])
        out["spearman_r_tracking"] = _spearman(x[tracking], y[tracking])
    return out


# The paper measures Fig. 4 and 5 with its surrogate as the plant ("we utilized the trained dynamics model as a
# surrogate for full-trajectory rollouts"), and its text gives one number: N_p = 50 fails at 124.94 mm.
PAPER_FIG5_MM = {50: 124.94}


def curve(evaluated: dict, axis: str, values, plant: str = "robot") -> dict:
    """Fig. 4 ('nr') or Fig. 5 ('np') numbers: {value: mean position error, mm} on the robot (plant="robot") or
    with the surrogate as the plant ("surrogate", the paper's protocol for these figures), for the values at hand."""
    return {int(v): evaluated[point_name(axis, v)][f"{plant}_mean_mm"] for v in values
            if point_name(axis, v) in evaluated}


def fig3(evaluated: dict, fit: dict):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.8))
    x, y = _points(evaluated)
    sweep_names = sweep_configs()
    sweep = np.array([n in sweep_names for n in evaluated])
    ax.scatter(x[sweep], y[sweep], c="C0", label="sweep policies (Fig. 4, 5)")
    ax.scatter(x[~sweep], y[~sweep], c="C1", marker="s", label="shipped policies")
    # log axes: the errors span 5 to 200 mm, and on a linear axis the policies that track crowd into a corner.
    # Each label sits just right of its point, moved up only as far as it must not to overlap the one below it
    # (a leader line then shows which point it names).
    ax.set_xscale("log")
    ax.set_yscale("log")
    ly, last, names = np.log10(y), -np.inf, list(evaluated)
    gap = 0.045 * (ly.max() - ly.min() + 1e-9)
    for k in np.argsort(ly):
        at = max(ly[k], last + gap)
        moved = at - ly[k] > 0.5 * gap
        ax.annotate(names[k], (x[k], y[k]), xytext=(x[k] * 1.12, 10 ** at), fontsize=8, va="center",
                    arrowprops=dict(arrowstyle="-", lw=0.4, color="0.5") if moved else None)
        last = at
    ax.set_xlim(0.7 * x.min(), 3.0 * x.max())
    grid = np.geomspace(0.7 * x.min(), 1.2 * x.max(), 50)
    tracking = f", {fit['pearson_r_tracking']:.2f} without those above {fit['diverged_above_mm']:g} mm" \
        if "pearson_r_tracking" in fit else ""
    ax.plot(grid, fit["slope"] * grid + fit["intercept_mm"], "k--",
            label=f"robot = {fit['slope']:.2f} x surrogate + {fit['intercept_mm']:.1f} mm\nr = {fit['pearson_r']:.2f}"
                  f"{tracking}")
    ax.set_xlabel("error with the surrogate as plant (mm, log scale)")
    ax.set_ylabel("error on the robot (mm, log scale)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def fig_curve(points: dict, xlabel: str, title: str, on_surrogate: dict | None = None, paper: dict | None = None):
    """One sweep's curve on the robot, beside it the same policies with the surrogate as the plant (the paper's
    protocol for Fig. 4 and 5) and the paper's stated values."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ks = sorted(points)
    ax.plot(ks, [points[k] for k in ks], "o-", label="on the robot")
    if on_surrogate:
        ks = sorted(on_surrogate)
        ax.plot(ks, [on_surrogate[k] for k in ks], "s--", label="surrogate as the plant (the paper's protocol)")
    for k, v in (paper or {}).items():
        ax.plot([k], [v], "k*", markersize=11, label=f"the paper (its surrogate), N = {k}: {v:g} mm")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"position error at {SWEEP_SPEED_MM_S:g} mm/s (mm)")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def stage(out_dir=None, shipped: dict | None = None) -> dict:
    """Evaluate the sweep policies (and the shipped ones, for Fig. 3); write figures/fig3-5 and sweeps.json."""
    import matplotlib.pyplot as plt

    from ..atomic import save_figure, write_json

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    configs = sweep_configs()
    shipped_paths = {str(artefacts.CHECKPOINTS[name]) for name in config.SHIPPED}
    paths = {name: path for name, (path, _, _) in configs.items()
             if artefacts.path(path).exists() and str(path) not in shipped_paths}  # a shipped one: under its own name
    missing = sorted(n for n, (path, _, _) in configs.items() if not artefacts.path(path).exists())
    if missing:
        logger.info(f"  sweep policies missing ({', '.join(missing)}): train them with `tdcr-lite reproduce --retrain`")
    paths.update(shipped or {})
    evaluated = evaluate_policies(paths)
    report = {"evaluated": evaluated, "n_p_curve_mm": curve(evaluated, "np", N_P_VALUES),
              "n_r_curve_mm": curve(evaluated, "nr", N_R_VALUES),
              "n_p_curve_on_surrogate_mm": curve(evaluated, "np", N_P_VALUES, "surrogate"),
              "n_r_curve_on_surrogate_mm": curve(evaluated, "nr", N_R_VALUES, "surrogate"),
              "paper_fig5_mm": {str(k): v for k, v in PAPER_FIG5_MM.items()}, "speed_mm_s": SWEEP_SPEED_MM_S,
              "letters": list(SWEEP_LETTERS), "iterations_per_sweep_policy": config.SHIPPED["augmented"].train.iterations}
    figures = {}
    if len(evaluated) >= 3:
        report["fig3"] = correlation(evaluated)
        figures["fig3_surrogate_vs_robot.png"] = fig3(evaluated, report["fig3"])
    if report["n_r_curve_mm"]:
        figures["fig4_lookahead.png"] = fig_curve(report["n_r_curve_mm"], "look-ahead N_r (steps)",
                                                  f"Fig. 4: error vs N_r (N_p = {BASE_N_P})",
                                                  report["n_r_curve_on_surrogate_mm"])
    if report["n_p_curve_mm"]:
        figures["fig5_horizon.png"] = fig_curve(report["n_p_curve_mm"], "rollout horizon N_p (steps)",
                                                f"Fig. 5: error vs N_p (N_r = {BASE_N_R})",
                                                report["n_p_curve_on_surrogate_mm"], PAPER_FIG5_MM)
    np_curve = report["n_p_curve_mm"]
    if 50 in np_curve and any(k >= 150 for k in np_curve):
        report["np50_over_worst_np_ge150"] = np_curve[50] / max(v for k, v in np_curve.items() if k >= 150)
    timings = {name: e.pop("seconds") for name, e in evaluated.items()}  # in the run record, not the figures
    write_json(out / "sweeps.json", report, repeats=stored_repeats)
    for name, fig in figures.items():
        save_figure(fig, out / name, numbers=out / "sweeps.json")
        plt.close(fig)
    report["timings"] = {"evaluation_s": timings}
    if "fig3" in report:
        logger.info(f"  Fig. 3: slope {report['fig3']['slope']:.2f}, Pearson r {report['fig3']['pearson_r']:.2f} over "
            f"{report['fig3']['n_policies']} policies")
    return report
