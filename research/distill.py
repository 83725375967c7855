"""Can a policy learn more from the planner than from backpropagation through time? DAgger on the surrogate MPC.

The surrogate MPC (MPPI through the learned surrogate, `mpc.SurrogateMPCController`, Table I's deployable planner)
reads only what a policy reads, but costs K x H surrogate steps per control step. This script distils it into a
policy of the shipped augmented configuration, by DAgger (dataset aggregation) through the frozen surrogate,
never on the robot:

    round 0: the planner drives; every round after: the student drives
    for each round:
        sample WINDOWS windows of the training sessions, with the shipped augmented policy's references (section III)
        warm the surrogate state on N_i real steps (eq. 1, as in training)
        for STEPS control steps:
            label  a*_t  = the planner's action from (h_t, o_t) on r_t .. r_{t+H-1} (its plan warm-started)
            record (o_t, h_t, a_{t-1}, r_t .. r_{t+N_r-1}, a*_t)
            apply  a_t   = a*_t (round 0) or the student's constrain(a_{t-1} + pi(o_t, h_t, a_{t-1}, r_t)) (eq. 5)
            h_{t+1}, o_{t+1} = surrogate(h_t, o_t, a_t)                                           eq. (1)
        fit the student on every record so far: FIT_STEPS Adam steps on |(a_t - a*_t) / sigma_a|^2

Chosen before any distilled policy was trained, and written here: the planner's settings are the surrogate MPC's
(figures/surrogate_mpc.json "chosen"), run in float32 like training; DistillConfig's values and SEEDS = (0, 1)
below, its rounds such that a distilled policy costs about what a policy trained by BPTT at N_p = 250 costs here
(295 s, its share of a stack of five; one round took 81 s, timed before any distilled policy was evaluated); the
criterion is every shipped choice's, the step-weighted position error on the tuning set (figure eight, square,
triangle at 23 / 38 / 58 mm/s) on the robot; Table I's 15 letter-speed pairs are reported and not used to
choose. The policies trained by backpropagation through time that it is measured against are the seed study's
(the tuning set's runs in figures/seed_tuning.json, the letters' in figures/seeds.json) with their training
seconds. Fine-tuning the distilled policy by eq. (7) is not done here.

Checkpoints go to --workdir (a rerun evaluates what is there). It prints figures and writes --out (JSON); it
asserts nothing.

    python research/distill.py [--seeds 0 1] [--workdir build/distill]
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import time
import sys
from pathlib import Path

import numpy as np
import torch

from tdcr_lite import bptt, data, trajectories
from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from tdcr_lite.atomic import read_json, write_json
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import summarise, track_many
from tdcr_lite.paper import artefacts, config, training
from studies import seed_tuning
from tdcr_lite.policy import Policy, save_policy
from tdcr_lite.train_policy import make_window
from tdcr_lite.runtime import show_progress

from studies import oracle_floor
from studies.mpc import plan_through

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import run_recorded

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class DistillConfig:
    rounds: int = 4  # DAgger rounds; the planner drives in round 0, the student after (cost: below)
    windows: int = 32  # rollouts per round
    steps: int = 100  # control steps per rollout (the shipped N_p)
    fit_steps: int = 300  # Adam steps on the aggregate after each round
    batch: int = 256  # records per Adam step
    lr: float = 1e-3
    seed: int = 0


SEEDS = (0, 1)
POLICY, _SHIPPED_TRAIN = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
TRAIN = config.SHIPPED_HORIZON.applied(_SHIPPED_TRAIN)  # the augmented configuration at N_p = 100, where the study ran


def planner_config():
    """The surrogate MPC's settings (figures/surrogate_mpc.json), the teacher."""
    stored = read_json(artefacts.path(f"{artefacts.FIGURES}/surrogate_mpc.json"))
    return oracle_floor.stored_config(stored["chosen"])


@torch.no_grad()
def dagger_round(student, surrogate, dataset, starts, dcfg, mcfg, rng, expert_drives: bool, generator) -> dict:
    """One round's records {obs, h, a_prev, ref, label} from dcfg.windows rollouts through the surrogate."""
    n_r, horizon = POLICY.lookahead, mcfg.horizon_steps
    tcfg = dataclasses.replace(TRAIN, horizon_steps=dcfg.steps + max(horizon, n_r))  # references for the planner too
    window = make_window(dataset, rng.choice(starts, dcfg.windows), tcfg, 0, False, seed=int(rng.integers(2**31)))
    h, obs, a_prev = bptt.warm_start(surrogate, window)
    plan = torch.zeros(dcfg.windows, horizon, 9)
    records = {k: [] for k in ("obs", "h", "a_prev", "ref", "label")}
    for t in range(dcfg.steps):
        target = window.references[:, t:t + horizon].repeat_interleave(mcfg.samples, 0)
        label, plan = plan_through(surrogate, plan, h, obs, a_prev, target, mcfg, generator)
        ref = window.references[:, t:t + n_r]
        for key, value in zip(records, (obs, h[:, -1], a_prev, ref, label)):
            records[key].append(value.clone())
        a = label if expert_drives else student.act(obs, h[:, -1], a_prev, ref)  # eq. (5)
        h, obs = surrogate.step(h, obs, a)  # eq. (1)
        a_prev = a
    return {k: torch.cat(v) for k, v in records.items()}


def fit(student, records: dict, dcfg, generator, opt) -> float:
    """dcfg.fit_steps Adam steps of the student on the records; the last minibatch loss."""
    n, loss = len(records["label"]), torch.tensor(0.0)
    student.train()
    for _ in range(dcfg.fit_steps):
        idx = torch.randint(0, n, (min(dcfg.batch, n),), generator=generator)
        inputs = (records[k][idx] for k in ("obs", "h", "a_prev", "ref"))
        a = constrain_action(records["a_prev"][idx] + student(*inputs), MAX_MOTOR_SPEED_MM_S)  # eq. (5)
        loss = (((a - records["label"][idx]) / student.action_std) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    student.eval()
    return float(loss.detach())


def distil(dcfg: DistillConfig, out: Path) -> dict:
    """Train one distilled policy; save it at out (the package's checkpoint format); its record."""
    dataset = data.load(artefacts.path(artefacts.DATASET), min_sessions=data.MIN_TRAINING_SESSIONS)
    surrogate = bptt.frozen(training.shipped_surrogate())
    mcfg = planner_config()
    split = data.split_sessions(dataset.session_ids, seed=TRAIN.split_seed)
    pcfg = dataclasses.replace(POLICY, state_dim=surrogate.config.hidden)
    length = TRAIN.warmup_steps + dcfg.steps + max(mcfg.horizon_steps, pcfg.lookahead)
    starts = data.window_starts(dataset, split["train"], length)
    torch.manual_seed(dcfg.seed)
    student = Policy(pcfg, data.normalization(dataset, split["train"])).eval()
    opt = torch.optim.Adam(student.parameters(), lr=dcfg.lr)
    rng, generator = np.random.default_rng(dcfg.seed), torch.Generator().manual_seed(dcfg.seed)
    aggregate, history, t0 = None, [], time.perf_counter()
    for r in range(dcfg.rounds):
        t_label = time.perf_counter()
        new = dagger_round(student, surrogate, dataset, starts, dcfg, mcfg, rng, r == 0, generator)
        aggregate = new if aggregate is None else {k: torch.cat([aggregate[k], new[k]]) for k in new}
        t_fit = time.perf_counter()
        loss = fit(student, aggregate, dcfg, generator, opt)
        history.append({"round": r, "records": len(aggregate["label"]), "loss": loss,
                        "label_seconds": t_fit - t_label, "fit_seconds": time.perf_counter() - t_fit})
        logger.info(f"  seed {dcfg.seed} round {r}: {len(aggregate['label'])} records, loss {loss:.4f} "
            f"(labels {t_fit - t_label:.0f} s, fit {time.perf_counter() - t_fit:.0f} s)")
    seconds = time.perf_counter() - t0
    meta = {"configs": {"policy": dataclasses.asdict(pcfg), "train": dataclasses.asdict(TRAIN)},
            "distill": dataclasses.asdict(dcfg), "planner": dataclasses.asdict(mcfg), "history": history,
            "training_seconds": seconds}
    save_policy(out, student, meta=meta)
    return meta


def measure(path, model) -> dict:
    """One checkpoint on the robot: step-weighted position error (mm) on the tuning set and on Table I's pairs."""
    ctrl = load_controller(path, model)
    tuning = summarise(track_many(ctrl, seed_tuning.tuning_references()))
    letters = summarise(track_many(ctrl, trajectories.test_references()))
    return {"tuning_set_mm": {str(k): v["position_mm"] for k, v in tuning.items()},
            "letters_mm": {str(k): v["position_mm"] for k, v in letters.items()}}


def bptt_reference(seeds) -> dict:
    """The BPTT-trained augmented policies at the same seeds, from the stored studies: {label: {"tuning_set_mm",
    "letters_mm": per seed, "training_seconds": per policy}}: the shipped N_p = 100 configuration and N_p = 250
    at its chosen alpha (tuning set: figures/seed_tuning.json; letters: figures/seeds.json; seconds: each
    checkpoint's, a stack's time shared among its members)."""
    from studies import seeds as study
    from tdcr_lite.policy import load_policy

    tuned = read_json(artefacts.path(f"{artefacts.FIGURES}/seed_tuning.json"))["choice"]["augmented"]
    letters = read_json(artefacts.path(f"{artefacts.FIGURES}/seeds.json"))["statistics"]["letters"]["arms"]
    tuning = {"augmented": tuned["reference"], "augmented_np250": tuned["candidates"][str(tuned["chosen"])]}
    specs, out = study.checkpoints(), {}
    for arm, label in (("augmented", "BPTT, N_p = 100"), ("augmented_np250", "BPTT, N_p = 250")):
        per_seed = dict(zip(letters[arm]["seeds"], letters[arm]["position_mm"]["average"]["per_seed"]))
        seconds = []
        for s in seeds:
            path = artefacts.path(specs[arm, s][0])
            if path.exists():
                meta = load_policy(path)[1]["meta"]
                seconds.append(meta.get("training_seconds", float("nan")) / len(meta.get("stack_seeds", [0])))
        tuned_seeds = tuning[arm]["per_seed"]
        out[label] = {"tuning_set_mm": [tuned_seeds[s] for s in seeds if s < len(tuned_seeds)],
                      "letters_mm": [per_seed[s] for s in seeds if s in per_seed], "training_seconds": seconds}
    return out


def main(argv=None) -> None:
    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--workdir", type=Path, default=Path("build") / "distill")
    ap.add_argument("--out", type=Path, default=Path("build") / "distill" / "results.json")
    ap.add_argument("--rounds", type=int, help="override DistillConfig.rounds (a smoke run)")
    ap.add_argument("--windows", type=int, help="override DistillConfig.windows (a smoke run)")
    ap.add_argument("--steps", type=int, help="override DistillConfig.steps (a smoke run)")
    ap.add_argument("--fit-steps", type=int, help="override DistillConfig.fit_steps (a smoke run)")
    ap.add_argument("--no-eval", action="store_true", help="train only")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    args.workdir.mkdir(parents=True, exist_ok=True)
    overrides = {k: v for k, v in (("rounds", args.rounds), ("windows", args.windows), ("steps", args.steps),
                                   ("fit_steps", args.fit_steps)) if v is not None}
    results = read_json(args.out) if args.out.exists() else {}
    model = training.shipped_surrogate()
    for seed in args.seeds:
        dcfg = DistillConfig(seed=seed, **overrides)
        name = f"seed {seed}" + "".join(f" {k} {v}" for k, v in overrides.items())
        path = args.workdir / (name.replace(" ", "_") + ".pt")
        if name not in results:
            meta = distil(dcfg, path)
            row = {"checkpoint": str(path), "training_seconds": meta["training_seconds"], "history": meta["history"]}
            if not args.no_eval:
                row.update(measure(path, model))
            results[name] = row
            write_json(args.out, results)
        row = results[name]
        per_speed = lambda mm: " / ".join(f"{v:.2f}" for v in mm.values())  # 23 / 38 / 58 mm/s / average
        print(f"distilled {name}: training {row['training_seconds']:.0f} s"
              + (f", tuning set {per_speed(row['tuning_set_mm'])} mm, letters {per_speed(row['letters_mm'])} mm"
                 if "letters_mm" in row else "")
              + ", fit loss by round " + " / ".join(f"{h['loss']:.3f}" for h in row["history"]), flush=True)
    rows = [results[f"seed {seed}" + "".join(f" {k} {v}" for k, v in overrides.items())] for seed in args.seeds]
    if all("letters_mm" in r for r in rows):
        print(f"distilled at seeds {args.seeds}: mean tuning set "
              f"{np.mean([r['tuning_set_mm']['average'] for r in rows]):.2f} mm, letters "
              f"{np.mean([r['letters_mm']['average'] for r in rows]):.2f} mm", flush=True)
    for label, ref in bptt_reference(args.seeds).items():
        tuned, letters = (" / ".join(f"{v:.2f}" for v in ref[k]) for k in ("tuning_set_mm", "letters_mm"))
        print(f"{label} at seeds {args.seeds}: tuning set {tuned} mm (mean {np.mean(ref['tuning_set_mm']):.2f}), "
              f"letters {letters} mm (mean {np.mean(ref['letters_mm']):.2f}), training "
              f"{[round(v) for v in ref['training_seconds']]} s per policy", flush=True)


if __name__ == "__main__":
    run_recorded(main, __file__)
