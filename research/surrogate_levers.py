"""Why is the GRU surrogate only a little better than the memoryless MLP?

The target set here is a 50-step position error at most half the best baseline's; the shipped tiny
models reach 0.88. This script trains the GRU surrogate and the memoryless MLP the same way (the shipped
`SurrogateTrainConfig`, so the same 2,500 iterations, ~8 and ~2 minutes on one core) on variants of the data, the
robot or the training, and prints for each the 1 / 50 / 250-step position errors on the variant's own test
sessions, the 50-step ratio, and the 50-step errors on the sessions each model was trained on (the
generalisation gap). The `time_split` variant trains on the first 24 s of each training session and also reports
the last 6 s of those sessions (seen sessions, new trajectories) beside unseen sessions. It prints figures; it
asserts nothing. Models and datasets go to --workdir (reused on a rerun: training resumes or is skipped).

    python research/surrogate_levers.py [--variants NAME ...] [--kinds gru mlp] [--workdir DIR] [--policies]
                                          [--policy-seed N] [--policy-names NAME ...] [--reachable]

The torsion variants twist the true robot's sections (`RobotParams.section_torsion_per_rad`) for the data collection and
the evaluation; --reachable evaluates the policies and the Jacobian on references whose IK is solved on the
variant robot's own kinematics (reachable by construction) instead of the nominal model's.
"""
from __future__ import annotations

import argparse
import sys
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import data, prediction, surrogate
from tdcr_lite.paper import artefacts, config
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.robot import RobotParams
from tdcr_lite.surrogate import SurrogateConfig
from tdcr_lite.train_surrogate import SurrogateTrainConfig, train

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _reachable import reachable_letter
from _levers import run_recorded

TIME_SPLIT_STEP = 1200  # time_split: rows from this step on (24 s at 50 Hz) are held out of training
VARIANTS = {  # name -> (CollectionConfig overrides, RobotParams overrides, SurrogateTrainConfig overrides)
    "shipped_data": ({}, {}, {}),
    "sessions_x5": ({"n_sessions": 200, "seed": 7}, {}, {}),  # 5 x the data (34 MB, not shipped: the cap is 10 MB)
    "sessions_x5_long": ({"n_sessions": 200, "seed": 7}, {}, {"iterations": 7500}),  # and 3 x the training (~25 min)
    "sessions_80x15s": ({"n_sessions": 80, "duration_s": 15.0}, {}, {}),  # same size, twice the sessions
    "rollout_100": ({}, {}, {"rollout_steps": 100}),
    "mode_0p9hz": ({}, {"mode_frequency_hz": 0.9, "mode_damping_ratio": 0.08, "creep_fraction": 0.6}, {}),
    "time_split": ({}, {}, {}),
    "torsion_0p2": ({}, {"section_torsion_per_rad": 0.2}, {}),  # a robot the nominal Jacobian fails on (jacobian_robot_levers)
    "torsion_0p1": ({}, {"section_torsion_per_rad": 0.1}, {}),  # milder: reachability floor 1.45 mm / 3.62 deg
    # the paper's "policies fail out of distribution": pieces spread over a larger area, or fewer path types
    "offset_x2": ({"offset_mm": (100.0, 100.0, 50.0)}, {}, {}),
    "segments_only": ({"path_types": ("segment", "hold")}, {}, {}),
}
# --policies trains on the variant's own dataset, except these, whose recorded figures used the shipped one
POLICIES_ON_SHIPPED_DATA = {"sessions_x5", "sessions_x5_long", "sessions_80x15s"}


def _time_split(dataset: data.Dataset) -> data.Dataset:
    """The late rows of every session become session id + 1000 (their own, never trained on)."""
    session = dataset.session.copy()
    session[dataset.step >= TIME_SPLIT_STEP] += 1000
    return dataclasses.replace(dataset, session=session.astype(np.int32))


def _error_50(model, dataset, sessions) -> float:
    return prediction.horizon_errors(model, dataset, sessions, horizon=50)["position_mm"][49]


def run_variant(name: str, kinds, workdir: Path, iterations: int | None = None, policies: bool = False,
                policy_seed: int | None = None, policy_names=None, reachable: bool = False) -> None:
    coll, overrides, training = VARIANTS[name]
    robot = overrides  # RobotParams overrides
    if iterations is not None:  # a quick smoke run; the figures in the README use the shipped 2,500
        training = {**training, "iterations": iterations, "val_every": iterations, "checkpoint_every": iterations}
    workdir.mkdir(parents=True, exist_ok=True)
    data_path = artefacts.path(artefacts.DATASET) if not coll and not overrides else workdir / f"{name}.npz"  # the shipped file as is
    if not data_path.exists():
        data.save(data.from_collection(collect(CollectionConfig(**coll), dataclasses.replace(RobotParams(), **robot))),
                  data_path)
    dataset = data.load(data_path)
    split = data.split_sessions(dataset.session_ids)
    if name == "time_split":
        dataset = _time_split(dataset)
    # train() splits the sessions itself; for time_split the late parts (ids + 1000) must stay out of every split
    late = [s + 1000 for s in split["train"]]
    train_data = dataset.select(split["train"] + split["val"] + split["test"]) if name == "time_split" else dataset
    print(f"\n== {name} {coll} {overrides} {training}")
    errors, seen = {}, {}  # 50-step position error (mm) on the test sessions, on the training sessions
    for kind in kinds:
        out = workdir / f"{name}_{kind}.pt"
        t0 = time.perf_counter()
        model, history = train(train_data, SurrogateConfig(kind=kind), SurrogateTrainConfig(**training), out,
                               progress=False)
        curve = prediction.horizon_errors(model, dataset, split["test"], horizon=250)["position_mm"]
        errors[kind] = curve[49]
        seen[kind] = _error_50(model, dataset, split["train"])
        line = (f"   {kind}: 1 / 50 / 250 steps {curve[0]:.2f} / {curve[49]:.2f} / {curve[249]:.2f} mm; "
                f"training sessions at 50 steps {seen[kind]:.2f} mm")
        if name == "time_split":
            line += f"; last 6 s of the training sessions {_error_50(model, dataset, late):.2f} mm"
        print(line + f" ({history['seconds']:.0f} s of training, {time.perf_counter() - t0:.0f} s here)", flush=True)
    if {"gru", "mlp"} <= set(errors):
        print(f"   GRU / MLP at 50 steps on the test sessions: {errors['gru'] / errors['mlp']:.2f}; on the training "
              f"sessions: {seen['gru'] / seen['mlp']:.2f}")
    if policies:
        policy_data = artefacts.path(artefacts.DATASET) if name in POLICIES_ON_SHIPPED_DATA else data_path
        policies_through(workdir / f"{name}_gru.pt", workdir / name, policy_data,
                         dataclasses.replace(RobotParams(), **robot), iterations, policy_seed, policy_names,
                         reachable)


def policies_through(surrogate_path: Path, prefix: Path, data_path, params: RobotParams,
                     iterations: int | None = None, seed: int | None = None, names=None,
                     reachable: bool = False) -> None:
    """Train the shipped augmented and non-augmented policy configurations through this GRU (on the windows of
    data_path, ~15 min each) and print their errors on the robot `params`, beside the feedback-only and hybrid
    Jacobian baselines at their swept best on that robot: does a surrogate that predicts better make a better
    policy, and does a robot the Jacobian fails on leave room for one? reachable: evaluate on references solved
    on that robot's own kinematics (`_reachable.reachable_letter`) instead of the nominal model's."""
    from tdcr_lite import trajectories
    from tdcr_lite.paper import table1
    from tdcr_lite.evaluation import evaluate_all
    from tdcr_lite.paper.jacobian_sweep import sweep_jacobian
    from studies.tuning import TUNING
    from tdcr_lite.deployment import load_controller
    from tdcr_lite.train_policy import train as train_policy

    model, _ = surrogate.load(surrogate_path)
    if not reachable:
        references, tuning_reference = trajectories.test_references(params), None
    else:
        references = [reachable_letter(n, v, params) for v in trajectories.SPEEDS_MM_S
                      for n in trajectories.LETTERS]
        tuning_reference = reachable_letter(*TUNING, params)
    for name in names or ("augmented", "non_augmented"):
        pcfg, tcfg = config.SHIPPED[name].policy, config.SHIPPED[name].train
        tcfg = config.SHIPPED_HORIZON.applied(tcfg)  # at N_p = 100, where the study ran
        if iterations is not None:  # smoke run
            tcfg = dataclasses.replace(tcfg, iterations=iterations, val_every=iterations, checkpoint_every=iterations)
        out = Path(f"{prefix}_policy_{name}.pt")
        if seed is not None and seed != tcfg.seed:  # another training seed, beside the first
            tcfg, out = dataclasses.replace(tcfg, seed=seed), Path(f"{prefix}_policy_{name}_seed{seed}.pt")
        train_policy(data.load(data_path), model, dataclasses.replace(pcfg, state_dim=model.config.hidden),
                     tcfg, out, progress=False)
        _, summary = evaluate_all(load_controller(out, model), references, params)
        print(f"   {name} policy through it, on the robot: {_cells(summary)}", flush=True)
    sweep = sweep_jacobian(params=params, paths=(TUNING[0],), speeds=(TUNING[1],),
                           make_reference=(lambda n, v: tuning_reference) if reachable else None)
    jacobians = table1.controllers(sweep, params, names=[], jacobian_modes=("feedback", "hybrid"))
    for mode in ("feedback", "hybrid"):
        best = sweep["best"][mode]
        _, summary = evaluate_all(jacobians[f"jacobian_{mode}"], references, params)
        print(f"   Jacobian {mode} (swept: K = {best['gain_per_s']:g} /s, damping {best['damping']:g}): "
              f"{_cells(summary)}", flush=True)


def _cells(summary: dict) -> str:
    """'pos / ori' per speed and on average, mm and deg."""
    return " | ".join(f"{k:g} mm/s" if isinstance(k, float) else k for k in summary) + ": " + " | ".join(
        f"{v['position_mm']:.2f} mm {v['orientation_deg']:.1f} deg" for v in summary.values())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=["shipped_data", "sessions_x5"])
    ap.add_argument("--kinds", nargs="+", choices=("gru", "mlp"), default=["gru", "mlp"])
    ap.add_argument("--workdir", type=Path, default=Path("build") / "surrogate_levers")
    ap.add_argument("--policies", action="store_true",
                    help="also train the shipped augmented and non-augmented policies through each variant's GRU")
    ap.add_argument("--iterations", type=int, help="override the training length (a quick smoke run)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a busy 2-core machine)")
    ap.add_argument("--policy-seed", type=int, help="train the --policies with this training seed (default: shipped)")
    ap.add_argument("--policy-names", nargs="+", choices=("augmented", "non_augmented"),
                    help="which policies --policies trains (default: both)")
    ap.add_argument("--reachable", action="store_true",
                    help="evaluate on references solved on the variant robot's true kinematics (default: nominal)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    for name in args.variants:
        run_variant(name, args.kinds, args.workdir, args.iterations, args.policies, args.policy_seed,
                    args.policy_names, args.reachable)


if __name__ == "__main__":
    run_recorded(main, __file__)
