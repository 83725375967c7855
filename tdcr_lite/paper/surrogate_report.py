"""The shipped surrogate against its baselines, on held-out test sessions and on a long free run of the robot.
Writes figures/surrogate_horizon.{json,md,png} and figures/surrogate_long_run.png."""
from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import matplotlib
import numpy as np

from .. import __version__, data, prediction, surrogate
from ..atomic import atomic_write, read_json, save_figure, write_json
from ..collect import CollectionConfig, collect
from ..evaluation import stored_repeats
from . import artefacts

logger = logging.getLogger(__name__)

LONG_RUN = CollectionConfig(n_sessions=1, duration_s=75.0, seed=1000)  # a fresh session, never in the dataset
REPORT_HORIZONS = (1, 50, 250)
GAP_HORIZON = 50  # steps: the horizon at which training-session and test-session errors are compared


def load_models(surrogate_path=None, mlp_path=None, device="cpu") -> dict:
    """The four predictors compared in notebook 01, by display name (default: the shipped surrogates)."""
    gru, _ = surrogate.load(surrogate_path or artefacts.path(artefacts.SURROGATE), device)
    mlp, _ = surrogate.load(mlp_path or artefacts.path(artefacts.MLP), device)
    return {"GRU surrogate (eq. 1)": gru, "memoryless MLP": mlp,
            "nominal kinematics": prediction.NominalKinematics(), "zero-order hold": prediction.ZeroOrderHold()}


def long_run(duration_s: float = LONG_RUN.duration_s) -> dict:
    """duration_s (default 75 s) of the collection protocol on a session the models have never seen (arrays as in
    a Dataset)."""
    return collect(replace(LONG_RUN, duration_s=duration_s))["arrays"]


def evaluate(dataset: data.Dataset, models: dict, n_windows: int = 256, horizon: int = 250, warmup: int = 50,
             long_run_s: float = LONG_RUN.duration_s) -> dict:
    """Error-versus-horizon curves on the test sessions, a free run of long_run_s (s), and, for the learned models,
    the same curves up to 50 steps on their own training sessions (the generalisation gap: how much of the test
    error is having seen too few sessions rather than lacking memory)."""
    split = data.split_sessions(dataset.session_ids)
    curves = {name: prediction.horizon_errors(m, dataset, split["test"], warmup=warmup, horizon=horizon,
                                              n_windows=n_windows) for name, m in models.items()}
    train_curves = {name: prediction.horizon_errors(m, dataset, split["train"], warmup=warmup,
                                                    horizon=min(horizon, GAP_HORIZON), n_windows=n_windows)
                    for name, m in models.items() if isinstance(m, surrogate.Surrogate)}
    run = long_run(long_run_s)
    runs = {name: prediction.free_run(m, run["obs"], run["action"], run["true_pose"], warmup=warmup)
            for name, m in models.items()}
    return {"curves": curves, "train_curves": train_curves, "long_run": runs, "test_sessions": split["test"],
            "long_run_config": replace(LONG_RUN, duration_s=long_run_s)}


def summary(result: dict) -> dict:
    """Errors at the report horizons, the 50-step ratio to the best baseline, and the long-run means."""
    rows = {}
    for name, c in result["curves"].items():
        horizons = [k for k in REPORT_HORIZONS if k <= len(c["position_mm"])]
        rows[name] = {f"position_mm_{k}": c["position_mm"][k - 1] for k in horizons}
        rows[name].update({f"orientation_deg_{k}": c["orientation_deg"][k - 1] for k in horizons})
        lr = result["long_run"][name]
        rows[name]["long_run_position_mm"] = float(np.mean(lr["position_mm"]))
        rows[name]["long_run_orientation_deg"] = float(np.mean(lr["orientation_deg"]))
        train = result.get("train_curves", {}).get(name)
        if train is not None and len(train["position_mm"]) >= GAP_HORIZON:
            rows[name][f"train_position_mm_{GAP_HORIZON}"] = train["position_mm"][GAP_HORIZON - 1]
    names = list(rows)
    best_baseline = min(rows[n]["position_mm_50"] for n in names[1:])
    out = {"models": rows, "ratio_50_to_best_baseline": rows[names[0]]["position_mm_50"] / best_baseline}
    gap = f"train_position_mm_{GAP_HORIZON}"
    learned = [n for n in names[1:] if gap in rows[n]]
    if gap in rows[names[0]] and learned:  # the same ratio where the models have seen the trajectories
        out["ratio_50_training_sessions"] = rows[names[0]][gap] / min(rows[n][gap] for n in learned)
    return out


def write(result: dict, out_dir=None, history: dict | None = None) -> dict:
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import plots

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    s = summary(result)
    report = {"summary": s, "curves": result["curves"], "train_curves": result.get("train_curves", {}),
              "test_sessions": result["test_sessions"],
              "long_run_seed": result["long_run_config"].seed, "long_run_s": result["long_run_config"].duration_s,
              "tdcr_lite_version": __version__, "command": "tdcr-lite reproduce"}
    if history is not None:
        report["training"] = history
    write_json(out / "surrogate_horizon.json", report, repeats=stored_repeats)
    stored = read_json(out / "surrogate_horizon.json")["summary"]  # the table from the stored numbers: kept when they
    s = {**stored, "models": {name: stored["models"][name] for name in s["models"]}}  # repeat; rows in their order
    gap = f"train_position_mm_{GAP_HORIZON}"
    lines = ["| model | pos. 1 step (mm) | pos. 50 steps (mm) | pos. 250 steps (mm) | orient. 50 steps (deg) | 74 s free run (mm) "
             "| pos. 50 steps, training sessions (mm) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in s["models"].items():
        seen = f"{r[gap]:.2f}" if gap in r else "-"
        lines.append(f"| {name} | {r['position_mm_1']:.2f} | {r['position_mm_50']:.2f} | {r.get('position_mm_250', float('nan')):.2f} | "
                     f"{r['orientation_deg_50']:.2f} | {r['long_run_position_mm']:.1f} | {seen} |")
    lines.append("")
    lines.append(f"50-step position error of the surrogate / best baseline: {s['ratio_50_to_best_baseline']:.2f}")
    if "ratio_50_training_sessions" in s:
        lines.append(f"The same ratio on the sessions the learned models were trained on: {s['ratio_50_training_sessions']:.2f}")
    lines += [f"{name}: test / training sessions at 50 steps = {r['position_mm_50'] / r[gap]:.2f}"
              for name, r in s["models"].items() if gap in r]
    with atomic_write(out / "surrogate_horizon.md", "w") as f:
        f.write("# Surrogate prediction error versus horizon (test sessions, `tdcr-lite reproduce`)\n\n" + "\n".join(lines) + "\n")
    for name, fig in (("surrogate_horizon.png", plots.horizon_curves(result["curves"])),
                      ("surrogate_long_run.png", plots.long_run(result["long_run"]))):
        save_figure(fig, out / name, numbers=out / "surrogate_horizon.json")
        plt.close(fig)
    return report


def stage(data_path=None, out_dir=None) -> dict:
    """Evaluate the shipped surrogate and its baselines; write figures/surrogate_*."""
    dataset = data.load(data_path or artefacts.path(artefacts.DATASET))
    result = evaluate(dataset, load_models())
    report = write(result, out_dir)
    for name, r in report["summary"]["models"].items():
        logger.info(f"  {name:24s} position error 1/50/250 steps: {r['position_mm_1']:6.2f} {r['position_mm_50']:6.2f} "
            f"{r['position_mm_250']:7.2f} mm; 74 s free run {r['long_run_position_mm']:6.1f} mm")
    logger.info(f"  surrogate / best baseline at 50 steps: {report['summary']['ratio_50_to_best_baseline']:.2f} "
        f"(on the training sessions: {report['summary'].get('ratio_50_training_sessions', float('nan')):.2f})")
    return report
