"""Table I and Fig. 2: the shipped policies and the swept Jacobian baseline tracking the test letters on the robot.

Every number here comes from closed-loop runs on the synthetic robot (`evaluation.track`), never the surrogate.
The shipped policies (`SHIPPED`) are trained by `train_shipped` with the configurations below; the Jacobian
variants take the best gain and damping of each mode from the documented sweep (`evaluation.sweep_jacobian`).
"""
from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from . import data, surrogate_report, trajectories
from .atomic import atomic_write, save_figure, write_json
from .evaluation import (HOLD_TAIL_S, TUNING, evaluate_all, hold_numbers, oscillation_sweep, setpoint_hold, summarise,
                         sweep_jacobian, track_many)
from .jacobian import JacobianConfig, JacobianController
from .policy import PolicyConfig
from .robot import RobotParams
from .train_policy import PolicyTrainConfig, load_controller, load_policy, train

# alpha of eq. (9), 1/(mm/s)^2, for the shipped policies: chosen like the Jacobian's gain, on the tuning figure
# eight (never a test letter), among policies trained with the authors' 10/9 and smaller values (docs/tuning.md),
# at N_p = 100 (`tune_action_weight`).
SHIPPED_ACTION_WEIGHT = 0.1111  # the authors 10/9, divided by 10
SHIPPED_HORIZON = 250  # N_p, steps (the paper's), chosen the same way at that alpha (`tune_horizon`)
SHIPPED_MOTION_WEIGHT = 1e-3  # beta of the position-only policy, 1/(mm/s)^2 (`tune_motion_weight`; not in the paper)
SHIPPED_ORIENTATION_AMPLITUDE_RAD = 0.0  # orientation A_b = A_s,max = A_w, rad (paper 0.1; tune_orientation_amplitude)
SHIPPED_POSITION_SCALE = 1.0  # A_b, A_s,max, A_w for position x this (paper 1: 20, 25, 20 mm; `tune_position_scale`)
SHIPPED_MASK_PROBABILITY = 0.75  # P(M_d = 1): follow the moving path in dimension d (paper 0.5; tune_mask_probability)


def with_amplitudes(cfg: PolicyTrainConfig, orientation_rad: float | None = None,
                    position_scale: float | None = None) -> PolicyTrainConfig:
    """cfg with section III's three orientation amplitudes (bias, sine, step) set to orientation_rad (rad) and/or
    its three position amplitudes multiplied by position_scale."""
    aug = cfg.augmentation
    if orientation_rad is not None:
        aug = replace(aug, bias_rad=orientation_rad, sine_amplitude_rad=orientation_rad, step_rad=orientation_rad)
    if position_scale is not None:
        aug = replace(aug, bias_mm=aug.bias_mm * position_scale, step_mm=aug.step_mm * position_scale,
                      sine_amplitude_mm=aug.sine_amplitude_mm * position_scale)
    return replace(cfg, augmentation=aug)


# The paper's augmentation at the tuned alpha and N_p. The augmentation choices made after that (amplitudes, mask)
# are the 6-D augmented policy's: the non-augmented policy does not augment, and the position-only policy keeps the
# paper's augmentation, with which its beta was tuned (the later choices were not repeated for it).
_TUNED_TRAIN = PolicyTrainConfig(augment=True, action_weight=SHIPPED_ACTION_WEIGHT, horizon_steps=SHIPPED_HORIZON)
_ORIENTATION_TUNED_TRAIN = with_amplitudes(_TUNED_TRAIN, orientation_rad=SHIPPED_ORIENTATION_AMPLITUDE_RAD)
_AMPLITUDES_TUNED_TRAIN = with_amplitudes(_ORIENTATION_TUNED_TRAIN, position_scale=SHIPPED_POSITION_SCALE)


def with_mask_probability(cfg: PolicyTrainConfig, p: float) -> PolicyTrainConfig:
    """cfg with section III's mixing-mask probability P(M_d = 1) set to p."""
    return replace(cfg, augmentation=replace(cfg.augmentation, mask_probability=p))


SHIPPED = {  # name -> (checkpoint, policy config, training config)
    "augmented": ("data_sample/policy_augmented.pt", PolicyConfig(),
                  with_mask_probability(_AMPLITUDES_TUNED_TRAIN, SHIPPED_MASK_PROBABILITY)),
    "non_augmented": ("data_sample/policy_non_augmented.pt", PolicyConfig(), replace(_TUNED_TRAIN, augment=False)),
    "position_only": ("data_sample/policy_position_only.pt", PolicyConfig(position_only=True),
                      replace(_TUNED_TRAIN, motion_weight=SHIPPED_MOTION_WEIGHT)),
}
ROW_LABELS = {
    "augmented": "Ours (w/ augmentation)",
    "non_augmented": "Dataset ref (w/o aug.)",
    "jacobian_hybrid": "Jacobian-based (hybrid)",
    "jacobian_feedback": "Jacobian feedback-only",
    "jacobian_feedforward": "Jacobian feedforward-only",
    "position_only": "Ours (pos-only)",
}
# The paper's Table I (position mm, orientation deg) at 23 / 38 / 58 mm/s and the step average.
PAPER_TABLE1 = {
    "augmented": [(12.49, 4.9), (14.04, 6.4), (18.96, 6.9), (14.25, 5.8)],
    "non_augmented": [(25.32, 7.2), (30.39, 8.2), (36.10, 10.0), (29.00, 8.1)],
    "jacobian_hybrid": [(24.46, 23.1), (32.97, 21.9), (43.61, 20.9), (30.84, 22.3)],
    "position_only": [(9.79, None), (13.41, None), (17.27, None), (12.37, None)],
}
FIG2_SPEED_MM_S = 38.0



def shipped_surrogate():
    """The shipped GRU surrogate (eval mode): the model every policy here trains through and deploys with."""
    from . import surrogate

    return surrogate.load(surrogate_report.SURROGATE_PATH)[0]


def train_configs(configs: dict, data_path=data.DEFAULT_PATH, progress: bool = True, log=print) -> dict:
    """Train (or resume) each {name: (checkpoint, PolicyConfig, PolicyTrainConfig)} through the shipped surrogate,
    its state size taken from the surrogate; {name: training history}."""
    dataset, model = data.load(data_path), shipped_surrogate()
    histories = {}
    for name, (path, pcfg, tcfg) in configs.items():
        _, histories[name] = train(dataset, model, replace(pcfg, state_dim=model.config.hidden), tcfg, path,
                                   progress=progress, log=log)
    return histories


def train_shipped(data_path=data.DEFAULT_PATH, names=None, iterations: int | None = None, progress: bool = True,
                  log=print, action_weight: float | None = None, out=None, horizon_steps: int | None = None,
                  motion_weight: float | None = None) -> dict:
    """Train (or resume) the shipped policies through the shipped surrogate; {name: training record}.
    iterations / action_weight / horizon_steps / motion_weight override the shipped configuration, out the
    checkpoint path (one name)."""
    overrides = {k: v for k, v in (("iterations", iterations), ("action_weight", action_weight),
                                   ("horizon_steps", horizon_steps), ("motion_weight", motion_weight)) if v is not None}
    configs = {name: (out or SHIPPED[name][0], SHIPPED[name][1], replace(SHIPPED[name][2], **overrides))
               for name in names or SHIPPED}
    train_configs(configs, data_path, progress, log)
    records = {}
    for name, (path, _, _) in configs.items():
        records[name] = training_record(path)
        log(f"trained {path}: {records[name]['iterations']} iterations in {records[name]['seconds']:.0f} s")
    return records


def training_record(path) -> dict:
    """Iterations, training seconds and best iteration of a policy checkpoint, from its metadata."""
    _, payload = load_policy(path)
    meta = payload["meta"]
    return {"path": str(path), "iterations": meta.get("iterations_total"), "seconds": meta.get("training_seconds"),
            "best_iteration": meta.get("iteration"), "val_objective": meta.get("val_objective")}


def controllers(sweep: dict, params: RobotParams = RobotParams(), names=None, jacobian_modes=None) -> dict:
    """The Table I controllers: the shipped policies `names` (default all; with the shipped surrogate as state
    estimator) and the Jacobian variants `jacobian_modes` (default all three) at their best swept gain and damping."""
    names = list(SHIPPED) if names is None else list(names)
    model = shipped_surrogate() if names else None
    out = {name: load_controller(SHIPPED[name][0], model) for name in names}
    for mode in sweep["best"] if jacobian_modes is None else jacobian_modes:
        best = sweep["best"][mode]
        cfg = JacobianConfig(mode=mode, gain_per_s=best["gain_per_s"], damping=best["damping"])
        out[f"jacobian_{mode}"] = JacobianController(cfg, params)
    return out


def evaluate(controllers_: dict, references: list, params: RobotParams = RobotParams(), log=print) -> dict:
    """Track every reference with every controller: {name: {'results': [TrackingResult], 'summary', 'seconds'}}."""
    out = {}
    for name, ctrl in controllers_.items():
        t0 = time.perf_counter()
        results, summary = evaluate_all(ctrl, references, params)
        out[name] = {"results": results, "summary": summary, "seconds": time.perf_counter() - t0}
        avg = summary["average"]
        log(f"  {name:22s} {avg['position_mm']:6.2f} mm {avg['orientation_deg']:5.2f} deg "
            f"({out[name]['seconds']:.0f} s for {len(references)} runs)")
    return out


def table(evaluated: dict) -> dict:
    """Table I as numbers: {name: {speed or 'average': {position_mm, orientation_deg, smoothness_mm_s}}} plus the
    per-run rows and the ratios the issue asks about."""
    speeds = list(trajectories.SPEEDS_MM_S)
    rows = {name: {str(k): v for k, v in e["summary"].items()} for name, e in evaluated.items()}
    runs = {name: [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps, "position_mm": r.position_mm,
                    "orientation_deg": r.orientation_deg, "smoothness_mm_s": r.smoothness_mm_s}
                   for r in e["results"]] for name, e in evaluated.items()}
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
            if "position_only" in rows:
                c["position_only_not_worse"] = rows["position_only"][key]["position_mm"] <= aug["position_mm"]
            checks[key] = c
    return {"rows": rows, "runs": runs, "checks": checks, "speeds_mm_s": speeds,
            "seconds": {name: e["seconds"] for name, e in evaluated.items()}}


def markdown(tab: dict) -> str:
    """Table I in the paper's layout, this reproduction beside the paper's numbers."""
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
    lines += ["", "The paper's Table I (real robot):", "", f"| method | {head} |", "| --- |" + " --- |" * (2 * len(keys))]
    for name, vals in PAPER_TABLE1.items():
        cells = " | ".join(f"{p:.2f} | {'-' if o is None else f'{o:.1f}'}" for p, o in vals)
        lines.append(f"| {ROW_LABELS[name]} | {cells} |")
    if tab["checks"]:
        lines += ["", "| speed | augmented / best Jacobian (pos.) | augmented / non-augmented (pos.) | "
                  "augmented ori. below Jacobian | pos-only <= augmented |", "| --- | --- | --- | --- | --- |"]
        for k, c in tab["checks"].items():
            lines.append(f"| {k} | {c['position_ratio_to_best_jacobian']:.2f} ({c['best_jacobian']}) | "
                         f"{c.get('position_ratio_to_non_augmented', float('nan')):.2f} | "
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
            ax.plot(txy[:, 0], txy[:, 1], lw=1.0, label=f"{ROW_LABELS.get(name, name)}: {run.position_mm:.1f} mm")
        ax.set_title(f"{ref.name} at {speed_mm_s:g} mm/s")
        ax.set_aspect("equal", adjustable="datalim")  # same box for every letter, the line included
        ax.set_xlabel("u (mm)")
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    axes[0].set_ylabel("w (mm)")
    fig.tight_layout()
    return fig


def write(tab: dict, evaluated: dict, references: list, sweep: dict, training: dict, out_dir="figures") -> dict:
    """Write figures/table1.{json,md}, figures/fig2_tracking.png and figures/jacobian_sweep.json."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    report = {**tab, "training": training, "jacobian_sweep_best": sweep["best"],
              "command": "tdcr-lite reproduce", "policy_configs": {n: {"policy": asdict(p), "train": asdict(t)}
                                                                  for n, (_, p, t) in SHIPPED.items()}}
    write_json(out / "table1.json", report)
    write_json(out / "jacobian_sweep.json", sweep)
    with atomic_write(out / "table1.md", "w") as f:
        f.write("# Table I on the synthetic TDCR (`tdcr-lite reproduce`)\n\n" + markdown(tab))
    fig = fig2(evaluated, references)
    save_figure(fig, out / "fig2_tracking.png")
    plt.close(fig)
    return report


def stage(out_dir="figures", params: RobotParams = RobotParams(), log=print) -> dict:
    """Sweep the baseline, evaluate all controllers on the 15 trajectory-speed pairs, write Table I and Fig. 2."""
    t0 = time.perf_counter()
    sweep = sweep_jacobian(params=params)
    log(f"  Jacobian sweep on {sweep['tuning']['trajectory']}: {time.perf_counter() - t0:.0f} s; best "
        + ", ".join(f"{m} K={b['gain_per_s']:g} damping {b['damping']:g}" for m, b in sweep["best"].items()))
    references = trajectories.test_references(params)
    evaluated = evaluate(controllers(sweep, params), references, params, log=log)
    training = {name: training_record(path) for name, (path, _, _) in SHIPPED.items()}
    tab = table(evaluated)
    report = write(tab, evaluated, references, sweep, training, out_dir)
    for k, c in tab["checks"].items():
        log(f"  {k:>7s}: augmented / best Jacobian {c['position_ratio_to_best_jacobian']:.2f}, / non-augmented "
            f"{c.get('position_ratio_to_non_augmented', float('nan')):.2f}")
    return report


TUNING_DIR = Path("data_sample") / "tuning"
# The documented choices of the shipped training configuration, made one after the other on the tuning figure
# eight (never a test letter): alpha at the default N_p = 100, then N_p at that alpha, then the position-only
# policy's motion weight beta (not in the paper) at that N_p, then the augmentation's orientation amplitude, then
# the scale of its position amplitudes, then its mixing mask.
ACTION_WEIGHTS = (10.0 / 9, 0.4, 0.1111, 0.04, 0.01111)  # candidates for alpha, 1/(mm/s)^2; the first is the authors'
ALPHA_TUNING_HORIZON = PolicyTrainConfig().horizon_steps  # N_p while alpha was chosen
HORIZONS = (100, 250)  # candidates for N_p, steps; 250 is the paper's
MOTION_WEIGHTS = (0.0, 1e-5, 1e-4, 1e-3, 1e-2)  # candidates for beta of the position-only policy, 1/(mm/s)^2; 0 is eq. (9)
ORIENTATION_AMPLITUDES_RAD = (0.1, 0.05, 0.0)  # candidates for the orientation amplitudes, rad; 0.1 is the paper's
POSITION_SCALES = (1.0, 0.5, 0.25)  # candidates for the scale of the position amplitudes; 1 is the paper's
MASK_PROBABILITIES = (0.5, 0.75, 1.0)  # candidates for P(M_d = 1); 0.5 is the paper's, 1 always follows the path


OSCILLATION_GAINS = (2.0, 5.0, 10.0, 20.0)  # K, 1/s: from below to the top of the swept range


def oscillation_stage(best: dict, out_dir="figures", params: RobotParams = RobotParams(), log=print) -> dict:
    """Self-excited oscillation (robot-design.md, section 3): the Jacobian baseline at rising gains, at each
    variant's swept damping, and the augmented and non-augmented policies, holding a setpoint step on the robot
    (`evaluation.setpoint_hold`). best: the swept best row per Jacobian mode (`sweep_jacobian(...)["best"]`).
    Writes figures/setpoint_hold.{json,png}."""
    import matplotlib.pyplot as plt

    from . import plots

    t0 = time.perf_counter()
    reference = trajectories.setpoint_step(params=params)
    modes = tuple((m, best[m]["damping"]) for m in ("feedback", "hybrid"))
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
        log(f"  setpoint hold {r['mode']:>13s} {'K = %4g /s' % r['gain_per_s'] if 'gain_per_s' in r else '':>10s}: "
            f"last {HOLD_TAIL_S:g} s {r['tail_peak_to_peak_mm']:5.1f} mm peak to peak, {r['tail_speed_rms_mm_s']:5.1f} mm/s rms, "
            f"{r['tail_error_mm']:4.1f} mm from the setpoint")
    step = reference.poses[-1, :3] - reference.poses[0, :3]
    step_at_s = float(np.argmax(np.linalg.norm(reference.poses[:, :3] - reference.poses[0, :3], axis=1) > 0)
                      * params.dt_s)
    report = {"rows": rows, "step_mm": step.tolist(), "step_at_s": step_at_s, "reference": reference.name,
              "tail_s": HOLD_TAIL_S, "seconds": time.perf_counter() - t0,
              "command": "tdcr-lite setpoint-hold (a stage of tdcr-lite reproduce)"}
    write_json(Path(out_dir) / "setpoint_hold.json", report)
    fig = plots.setpoint_hold(holds, reference.poses[0, :3], step, step_at_s, HOLD_TAIL_S)
    save_figure(fig, Path(out_dir) / "setpoint_hold.png")
    plt.close(fig)
    return report


def tuning_error(path, model=None, params: RobotParams = RobotParams()) -> dict:
    """One policy checkpoint on the tuning figure eight at the three speeds, on the robot: summarise(...)."""
    ctrl = load_controller(path, model or shipped_surrogate())
    return summarise(track_many(ctrl, [trajectories.letter(TUNING[0], v, params) for v in trajectories.SPEEDS_MM_S], params))


def _tune(field: str, candidates: dict, shipped_value, report_name: str, data_path, out_dir, progress, log) -> dict:
    """Train (or resume) {value: (checkpoint, PolicyConfig, PolicyTrainConfig)}, measure each with
    `tuning_error`, keep the lowest step-weighted position error; write figures/<report_name>."""
    train_configs(candidates, data_path, progress, log)
    model = shipped_surrogate()
    rows = []
    for value, (path, _, _) in candidates.items():
        summary = tuning_error(path, model)
        rows.append({field: value, "checkpoint": str(path), **{str(k): v for k, v in summary.items()}})
        log(f"  {field} {value:g}: {summary['average']['position_mm']:.2f} mm, "
            f"{summary['average']['orientation_deg']:.2f} deg")
    best = min(rows, key=lambda r: r["average"]["position_mm"])
    report = {"rows": rows, f"best_{field}": best[field], f"shipped_{field}": shipped_value,
              "tuning_trajectory": TUNING[0], "speeds_mm_s": list(trajectories.SPEEDS_MM_S),
              "command": "tdcr-lite tune-policy"}
    write_json(Path(out_dir) / report_name, report)
    return report


def tuning_lines(report: dict) -> list[str]:
    """One line per candidate of a stored tuning report (figures/*_tuning.json): its value, the step-weighted
    errors on the tuning figure eight (mm, deg) and the position error at each speed (mm)."""
    field = next(k[len("best_"):] for k in report if k.startswith("best_"))
    speeds = [str(v) for v in report["speeds_mm_s"]]
    return [f"{field} {row[field]:7g}: figure eight {row['average']['position_mm']:6.2f} mm, "
            f"{row['average']['orientation_deg']:5.2f} deg ({' / '.join(f'{float(v):g}' for v in speeds)} mm/s: "
            + " / ".join(f"{row[k]['position_mm']:.1f}" for k in speeds) + ")" for row in report["rows"]]


def _alpha_checkpoint(tuning_dir, alpha: float) -> Path:
    return Path(tuning_dir) / f"policy_alpha_{alpha:.5f}.pt"


def tune_action_weight(weights=ACTION_WEIGHTS, data_path=data.DEFAULT_PATH, out_dir="figures",
                       tuning_dir=TUNING_DIR, progress: bool = True, log=print) -> dict:
    """The documented choice of alpha: one augmented policy per value (the shipped configuration otherwise, at
    N_p = ALPHA_TUNING_HORIZON), each tracking the tuning figure eight at the three speeds on the robot; the
    lowest step-weighted position error wins. Resumable; writes figures/action_weight_tuning.json."""
    pcfg, tcfg = SHIPPED["augmented"][1], replace(_TUNED_TRAIN, horizon_steps=ALPHA_TUNING_HORIZON)
    configs = {w: (_alpha_checkpoint(tuning_dir, w), pcfg, replace(tcfg, action_weight=w)) for w in weights}
    return _tune("action_weight", configs, SHIPPED_ACTION_WEIGHT, "action_weight_tuning.json", data_path, out_dir,
                 progress, log)


def tune_horizon(horizons=HORIZONS, data_path=data.DEFAULT_PATH, out_dir="figures", tuning_dir=TUNING_DIR,
                 progress: bool = True, log=print) -> dict:
    """The documented choice of N_p for the shipped policies: the augmented policy at the shipped alpha, one per
    horizon, on the tuning figure eight. Writes figures/horizon_tuning.json."""
    pcfg, tcfg = SHIPPED["augmented"][1], _TUNED_TRAIN
    configs = {n: (Path(tuning_dir) / f"policy_np{n}.pt", pcfg, replace(tcfg, horizon_steps=n)) for n in horizons}
    if ALPHA_TUNING_HORIZON in configs and tcfg.action_weight in ACTION_WEIGHTS:  # the same run as alpha's: reuse it
        configs[ALPHA_TUNING_HORIZON] = (_alpha_checkpoint(tuning_dir, tcfg.action_weight), pcfg,
                                         replace(tcfg, horizon_steps=ALPHA_TUNING_HORIZON))
    return _tune("horizon_steps", configs, tcfg.horizon_steps, "horizon_tuning.json", data_path, out_dir,
                 progress, log)


def tune_motion_weight(weights=MOTION_WEIGHTS, data_path=data.DEFAULT_PATH, out_dir="figures",
                       tuning_dir=TUNING_DIR, progress: bool = True, log=print) -> dict:
    """The documented choice of beta (bptt.CostWeights.motion) for the position-only policy, on the tuning figure
    eight (position error only counts: the policy is not given an orientation). Writes
    figures/motion_weight_tuning.json."""
    _, pcfg, tcfg = SHIPPED["position_only"]
    configs = {b: (Path(tuning_dir) / f"policy_position_only_beta_{b:g}.pt", pcfg, replace(tcfg, motion_weight=b))
               for b in weights}
    return _tune("motion_weight", configs, tcfg.motion_weight, "motion_weight_tuning.json", data_path, out_dir,
                 progress, log)


def tune_orientation_amplitude(amplitudes=ORIENTATION_AMPLITUDES_RAD, data_path=data.DEFAULT_PATH, out_dir="figures",
                               tuning_dir=TUNING_DIR, progress: bool = True, log=print) -> dict:
    """The documented choice of the orientation amplitudes of section III (bias, sine and step set alike) for the
    augmented policy at the tuned alpha and N_p, on the tuning figure eight. The paper's +-0.1 rad asks, at a given
    position, for orientations the 6-DOF robot may only reach elsewhere; this measures what that costs here.
    Writes figures/orientation_amplitude_tuning.json."""
    pcfg = SHIPPED["augmented"][1]
    configs = {a: (_orientation_checkpoint(tuning_dir, a), pcfg, with_amplitudes(_TUNED_TRAIN, orientation_rad=a))
               for a in amplitudes}
    paper = _TUNED_TRAIN.augmentation.bias_rad
    if paper in configs and SHIPPED_HORIZON in HORIZONS:  # the paper's amplitude is horizon tuning's run: reuse it
        configs[paper] = (Path(tuning_dir) / f"policy_np{SHIPPED_HORIZON}.pt", pcfg, _TUNED_TRAIN)
    return _tune("orientation_amplitude_rad", configs, SHIPPED_ORIENTATION_AMPLITUDE_RAD,
                 "orientation_amplitude_tuning.json", data_path, out_dir, progress, log)


def _orientation_checkpoint(tuning_dir, amplitude_rad: float) -> Path:
    return Path(tuning_dir) / f"policy_ori_{amplitude_rad:g}.pt"


def _position_checkpoint(tuning_dir, scale: float) -> Path:
    """The position-scale run; scale 1 is the orientation tuning's run of the same configuration."""
    if scale == 1.0 and SHIPPED_ORIENTATION_AMPLITUDE_RAD in ORIENTATION_AMPLITUDES_RAD:
        return _orientation_checkpoint(tuning_dir, SHIPPED_ORIENTATION_AMPLITUDE_RAD)
    return Path(tuning_dir) / f"policy_ori_{SHIPPED_ORIENTATION_AMPLITUDE_RAD:g}_pos_{scale:g}.pt"


def tune_position_scale(scales=POSITION_SCALES, data_path=data.DEFAULT_PATH, out_dir="figures",
                        tuning_dir=TUNING_DIR, progress: bool = True, log=print) -> dict:
    """The documented choice of the position amplitudes of section III (bias, sine and step, scaled together) at
    the chosen orientation amplitude, on the tuning figure eight. Writes figures/position_scale_tuning.json."""
    pcfg = SHIPPED["augmented"][1]
    configs = {s: (_position_checkpoint(tuning_dir, s), pcfg,
                   with_amplitudes(_ORIENTATION_TUNED_TRAIN, position_scale=s)) for s in scales}
    return _tune("position_scale", configs, SHIPPED_POSITION_SCALE, "position_scale_tuning.json", data_path,
                 out_dir, progress, log)


def tune_mask_probability(probabilities=MASK_PROBABILITIES, data_path=data.DEFAULT_PATH, out_dir="figures",
                          tuning_dir=TUNING_DIR, progress: bool = True, log=print) -> dict:
    """The documented choice of the mixing mask's P(M_d = 1) at the chosen amplitudes, on the tuning figure eight.
    With M_d = 0 a dimension's reference is the first pose plus the perturbations: a target to converge to rather
    than a path to anticipate. Writes figures/mask_probability_tuning.json."""
    pcfg = SHIPPED["augmented"][1]
    stem = f"policy_ori_{SHIPPED_ORIENTATION_AMPLITUDE_RAD:g}_pos_{SHIPPED_POSITION_SCALE:g}"
    configs = {p: (Path(tuning_dir) / f"{stem}_mask_{p:g}.pt", pcfg, with_mask_probability(_AMPLITUDES_TUNED_TRAIN, p))
               for p in probabilities}
    paper = _AMPLITUDES_TUNED_TRAIN.augmentation.mask_probability
    if paper in configs:  # the position-scale tuning's run of the same configuration: reuse it
        configs[paper] = (_position_checkpoint(tuning_dir, SHIPPED_POSITION_SCALE), pcfg, _AMPLITUDES_TUNED_TRAIN)
    return _tune("mask_probability", configs, SHIPPED_MASK_PROBABILITY, "mask_probability_tuning.json", data_path,
                 out_dir, progress, log)


TUNINGS = {"alpha": tune_action_weight, "horizon": tune_horizon, "motion": tune_motion_weight,
           "orientation": tune_orientation_amplitude, "position": tune_position_scale, "mask": tune_mask_probability}
