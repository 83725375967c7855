"""Does a policy with its own memory track better than the shipped MLP? The paper's recurrent policy as a lever.

The paper calls its policy "a 4-layer RNN"; the authors' code is an MLP fed the surrogate's top-layer state h_t,
which is what the package ships (`tdcr_lite.policy`): its memory is the recurrent surrogate's. This script
measures the other reading: the shipped augmented configuration (inputs, eq. (9) weights, N_p = 100, 600
iterations, batch 32, Adam with the cosine schedule, the best validation iteration kept) with the MLP's two
hidden layers of 128 replaced by two GRU layers of 128, whose state z carries from step to step:

    x_t = the shipped policy's input (o_t, a_{t-1}, r_t standardised, h_t)      (`Policy.inputs`)
    z_t = GRU(x_t, z_{t-1}), z = 0 at the first policy step                      (two layers)
    Delta a_t = std_a * W z_t,  a_t = constrain(a_{t-1} + Delta a_t)             # eq. (5)

It trains by BPTT through the frozen shipped surrogate exactly as `train_policy` does (eq. (7)-(10), the same
windows, augmentation draws and validation windows for a seed), z = 0 after each window's N_i warm-up. On the
robot z starts at 0 at the run's first step and carries through the whole run (an RNN policy's deployment; its
training rollouts are N_p = 100 steps long, a run is about 1,000-2,000).

Chosen before it was trained, and written here: SEEDS = (0, 1), as for every lever of `research/amortisation.py`,
measured first on the tuning figure eight at 23 / 38 / 58 mm/s, then, reported and not used to choose, on Table
I's letters; it "helps" by that script's rule (its seed interval on the figure eight below the shipped mean over
the package's ten seeds, which `research/amortisation.py --levers shipped` prints), and a lever that helps is
trained with FOLLOW_UP_SEEDS = (2, 3, 4) as well and reported over all five. Each policy is also measured on the
tuning set (figure eight, square, triangle: seed tuning's criterion), a measurement added after the figure eight's
and the letters' results were known (docs/findings.md says so). It prints figures and writes --out (JSON); it
asserts nothing.

Combined with the paper's N_p = 250 (`--horizon 250`, `config.PAPER_HORIZON`'s alpha, the MLP's best lever), as
the levers that helped are combined: COMBINED_SEEDS = (0, 1), measured on the figure eight, the letters and the
tuning set; the combination helps when its mean over those seeds on the tuning set (figure eight, square, triangle:
seed tuning's criterion, never a test path) lies below the MLP's at N_p = 250 on the same seeds
(`figures/seed_tuning.json`, the candidate at that alpha).

    python research/recurrent_policy.py [--seeds 0 1] [--horizon 100|250] [--workdir build/recurrent]
                                        [--iterations N]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from tdcr_lite import bptt, data, trajectories
from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from tdcr_lite.atomic import atomic_write
from tdcr_lite.deployment import StateEstimator, reference_window
from tdcr_lite.evaluation import EVAL_SEED, summarise, track_many
from tdcr_lite.paper import artefacts, config, training
from studies import seed_tuning, seeds
from studies.tuning import TUNING
from tdcr_lite.policy import Policy
from tdcr_lite.robot import ACTION_DIM
from tdcr_lite.runtime import EVAL_DTYPE, for_evaluation, show_progress
from tdcr_lite.train_policy import make_window, training_windows

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _levers import interval, multiples, run_recorded

logger = logging.getLogger(__name__)

SEEDS = (0, 1)
FOLLOW_UP_SEEDS = (2, 3, 4)  # for a lever that helped on SEEDS, as in research/amortisation.py
COMBINED_SEEDS = (0, 1)  # the recurrent policy at N_p = 250
POLICY, _TRAIN = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
TRAINING = {100: config.SHIPPED_HORIZON.applied(_TRAIN),  # the shipped augmented configuration, N_p = 100
            250: config.PAPER_HORIZON.applied(_TRAIN)}  # combined with the paper's N_p = 250 at the alpha chosen there
TRAIN = TRAINING[100]


class RecurrentPolicy(nn.Module):
    """The shipped policy's inputs through `layers` GRU layers of `hidden` units and a linear head.
    forward(obs (B, 24), h (B, state_dim), a_prev (B, 9), ref (B, N_r, 6), z (layers, B, hidden) or None)
    -> (Delta a (B, 9) mm/s, z)."""

    def __init__(self, policy_config, normalization):
        super().__init__()
        self.config = policy_config
        self.encoder = Policy(dataclasses.replace(policy_config, layers=1), normalization)  # its inputs() only
        del self.encoder.net
        n_in = self.encoder.inputs(torch.zeros(1, 24), torch.zeros(1, policy_config.state_dim), torch.zeros(1, 9),
                                   torch.zeros(1, policy_config.lookahead, policy_config.reference_dim)).shape[-1]
        widths = [n_in] + [policy_config.hidden] * policy_config.layers
        self.cells = nn.ModuleList(nn.GRUCell(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.head = nn.Linear(policy_config.hidden, ACTION_DIM)

    def initial_memory(self, batch: int, like: torch.Tensor) -> torch.Tensor:
        return like.new_zeros(len(self.cells), batch, self.config.hidden)

    def forward(self, obs, h, a_prev, ref, z=None):
        x = self.encoder.inputs(obs, h, a_prev, ref)
        z = self.initial_memory(obs.shape[0], obs) if z is None else z
        layers = []
        for cell, z_l in zip(self.cells, z):
            x = cell(x, z_l)
            layers.append(x)
        return self.encoder.action_std * self.head(x), torch.stack(layers)


def rollout(policy: RecurrentPolicy, surrogate, window: bptt.Window, n_steps: int, weights: bptt.CostWeights):
    """`bptt.rollout` with the policy's memory carried: -> eq. (7)'s objective."""
    n_r = policy.config.lookahead
    h, obs, a_prev = bptt.warm_start(surrogate, window)
    a_start, actions, preds, z = a_prev, [], [], None
    for i in range(n_steps):
        delta, z = policy(obs, h[:, -1], a_prev, window.references[:, i:i + n_r], z)  # eq. (5)
        a = constrain_action(a_prev + delta, MAX_MOTOR_SPEED_MM_S)
        h, obs = surrogate.step(h, obs, a)  # eq. (1)
        actions.append(a)
        preds.append(obs)
        a_prev = a
    costs = bptt.rollout_costs(window, preds, actions, a_start, weights, policy.config.position_only)
    return bptt.objective(costs, weights.discount)


def train(seed: int, out: Path, iterations: int, horizon: int = 100) -> dict:
    """Train one recurrent policy as `train_policy` trains the shipped one (its windows, schedule, clipping,
    validation) at N_p = horizon (TRAINING); keep the best validation weights at `out` (atomic). Returns its
    record."""
    base = TRAINING[horizon]
    cfg = dataclasses.replace(base, seed=seed, iterations=iterations, val_every=min(base.val_every, iterations))
    dataset = data.load(artefacts.path(artefacts.DATASET), min_sessions=data.MIN_TRAINING_SESSIONS)
    surrogate = bptt.frozen(training.shipped_surrogate())
    pcfg = dataclasses.replace(POLICY, state_dim=surrogate.config.hidden)
    split = data.split_sessions(dataset.session_ids, seed=cfg.split_seed)
    norm = data.normalization(dataset, split["train"])
    train_starts, val_window = training_windows(dataset, split, cfg, pcfg)
    torch.manual_seed(seed)
    policy = RecurrentPolicy(pcfg, norm)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.iterations, eta_min=cfg.lr_final)
    rng, weights = np.random.default_rng(seed), cfg.weights()
    best, t0 = math.inf, time.perf_counter()
    record = {"val_objective": [], "seed": seed, "iterations": iterations, "horizon_steps": horizon}
    policy.train()
    for it in range(cfg.iterations):
        window = make_window(dataset, rng.choice(train_starts, cfg.batch_size), cfg, pcfg.lookahead,
                             pcfg.position_only, seed=int(rng.integers(2**31)))
        objective = rollout(policy, surrogate, window, cfg.horizon_steps, weights)
        opt.zero_grad(set_to_none=True)
        objective.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.grad_clip)
        if not (torch.isfinite(objective) and torch.isfinite(grad_norm)):
            raise SystemExit(f"{out}: training diverged at iteration {it + 1}")
        opt.step()
        sched.step()
        if (it + 1) % cfg.val_every == 0 or it + 1 == cfg.iterations:
            policy.eval()
            with torch.no_grad():
                val = float(rollout(policy, surrogate, val_window, cfg.horizon_steps, weights))
            policy.train()
            record["val_objective"].append(val)
            if val < best:
                best, record["best_iteration"] = val, it + 1
                with atomic_write(out, "wb") as f:
                    torch.save({"policy_config": dataclasses.asdict(pcfg), "normalization": norm,
                                "state_dict": policy.state_dict()}, f)
            logger.info(f"  seed {seed} iteration {it + 1}: validation objective {val:.4f}")
    record["training_seconds"] = time.perf_counter() - t0
    return record


class RecurrentController:
    """The recurrent policy on the robot: h_t from `deployment.StateEstimator` (the shipped policy's), z carried
    through the run from 0, float64 copies; the `evaluation.track_many` controller protocol."""

    def __init__(self, policy: RecurrentPolicy, surrogate, warmup_steps: int):
        self.policy, self.surrogate = for_evaluation(policy), for_evaluation(surrogate)
        self.estimator = StateEstimator(self.surrogate, warmup_steps)
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.prev, self.z = None, None

    def keep_first(self, n: int) -> None:
        self.estimator.keep_first(n)
        if self.prev is not None:
            self.prev, self.z = tuple(x[:n] for x in self.prev), self.z[:, :n]

    @torch.no_grad()
    def act(self, obs, reference, t: int):
        obs = obs.to(EVAL_DTYPE)
        batch = obs.shape[0]
        h = self.estimator.state(batch, self.prev)
        a_prev = obs.new_zeros(batch, ACTION_DIM) if self.prev is None else self.prev[1]
        ref = reference_window(reference, t, self.policy.config.lookahead, batch, obs.device)
        delta, self.z = self.policy(obs, h[:, -1], a_prev, ref, self.z)
        a = constrain_action(a_prev + delta, MAX_MOTOR_SPEED_MM_S)
        self.prev = (obs, a)
        return a


def load(path: Path) -> RecurrentPolicy:
    payload = torch.load(path, weights_only=False)
    policy = RecurrentPolicy(type(POLICY)(**payload["policy_config"]), payload["normalization"])
    policy.load_state_dict(payload["state_dict"])
    return policy.eval()


MEASURED = ("figure8_mm", "letters_mm", "tuning_set_mm", "family_mm")


def measure(path: Path, model, what=MEASURED) -> dict:
    """Step-weighted position errors (mm), per speed and on average, on the figure eight, on Table I's pairs, on
    the tuning set (figure eight, square, triangle: `seed_tuning`'s criterion, never a test path) and on the
    held-out family (`seeds.references`, as the seed study runs it)."""
    ctrl = RecurrentController(load(path), model, TRAIN.warmup_steps)
    sets = {"figure8_mm": lambda: [trajectories.letter(TUNING[0], v) for v in trajectories.SPEEDS_MM_S],
            "letters_mm": trajectories.test_references, "tuning_set_mm": seed_tuning.tuning_references,
            "family_mm": lambda: seeds.references(["family"])["family"][0]}
    return {name: {k: v["position_mm"] for k, v in summarise(track_many(ctrl, sets[name](), seed=EVAL_SEED)).items()}
            for name in what}


def main(argv=None) -> None:
    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS),
                    help=f"training seeds (the first pass: {list(SEEDS)}; a lever that helped: {list(FOLLOW_UP_SEEDS)})")
    ap.add_argument("--workdir", type=Path, default=Path("build") / "recurrent")
    ap.add_argument("--out", type=Path, default=None, help="results JSON (default: WORKDIR/results.json)")
    ap.add_argument("--iterations", type=int, default=TRAIN.iterations, help="training length (a smoke run: 2)")
    ap.add_argument("--family", action="store_true", help="measure the held-out family too (about 2 min a policy)")
    ap.add_argument("--horizon", type=int, choices=sorted(TRAINING), default=100,
                    help="N_p: 100 (the lever alone) or 250 (combined with the paper's N_p, COMBINED_SEEDS)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    args.workdir.mkdir(parents=True, exist_ok=True)
    out = args.out or args.workdir / "results.json"
    results = json.loads(out.read_text()) if out.exists() else {}
    model = training.shipped_surrogate()
    for seed in args.seeds:
        at = "" if args.horizon == 100 else f", N_p {args.horizon}"
        key = f"seed {seed}, {args.iterations} iterations{at}"
        path = args.workdir / f"recurrent_seed{seed}_it{args.iterations}{at.replace(', N_p ', '_np')}.pt"
        if key not in results:
            results[key] = train(seed, path, args.iterations, args.horizon)
        missing = [k for k in MEASURED if k not in results[key] and (k != "family_mm" or args.family)]
        if missing:  # a new test set measures what is already trained
            results[key].update(measure(path, model, missing))
            with atomic_write(out, "w") as f:
                f.write(json.dumps(results, indent=1))
    for key, r in results.items():
        speeds = [k for k in r["figure8_mm"] if k != "average"]
        print(f"recurrent {key}: figure eight " + " / ".join(f"{r['figure8_mm'][k]:.2f}" for k in speeds)
              + f" / {r['figure8_mm']['average']:.2f} mm, letters "
              + " / ".join(f"{r['letters_mm'][k]:.2f}" for k in speeds) + f" / {r['letters_mm']['average']:.2f} mm ("
              + multiples([r["letters_mm"][k] for k in speeds]) + f"), training {r['training_seconds']:.0f} s, best "
              f"validation objective {min(r['val_objective']):.4f}", flush=True)
    for iterations, horizon in sorted({(r["iterations"], r.get("horizon_steps", 100)) for r in results.values()}):
        runs = [r for r in results.values() if (r["iterations"], r.get("horizon_steps", 100)) == (iterations, horizon)]
        eight, letters = ([r[k]["average"] for r in runs] for k in ("figure8_mm", "letters_mm"))
        by_speed = np.mean([[e for k, e in r["letters_mm"].items() if k != "average"] for r in runs], 0)
        for k in ("figure8_mm", "letters_mm"):  # the seed mean per speed and the range over seeds
            means = [np.mean([r[k][s] for r in runs]) for s in runs[0][k]]
            print(f"recurrent, {len(runs)} seeds, N_p {horizon}, {k[:-3]}: seed mean "
                  + " / ".join(f"{m:.2f}" for m in means) + f" mm (23 / 38 / 58 mm/s / average), range over seeds "
                  f"{min(r[k]['average'] for r in runs):.2f}-{max(r[k]['average'] for r in runs):.2f} mm", flush=True)
        tuning = [r["tuning_set_mm"]["average"] for r in runs]
        first = [r for r in runs if r["seed"] in seed_tuning.SEEDS]  # the seeds seed tuning measures
        print(f"recurrent, N_p {horizon}, tuning set over seeds {[r['seed'] for r in first]}: "
              f"{np.mean([r['tuning_set_mm']['average'] for r in first]):.2f} mm", flush=True)
        print(f"recurrent, {len(runs)} seeds at {iterations} iterations, N_p {horizon}: figure eight {np.mean(eight):.2f} mm "
              f"{np.round(interval(eight), 2).tolist()}, letters {np.mean(letters):.2f} mm "
              f"{np.round(interval(letters), 2).tolist()} ({multiples(list(by_speed))}), tuning set "
              f"{np.mean(tuning):.2f} mm {np.round(interval(tuning), 2).tolist()}; tuning set per seed "
              f"{[round(t, 2) for t in tuning]}", flush=True)
        family = [r["family_mm"]["average"] for r in runs if "family_mm" in r]
        if family:
            print(f"  held-out family over {len(family)} seeds: {np.mean(family):.2f} mm "
                  f"{np.round(interval(family), 2).tolist()}, per seed {[round(f, 2) for f in family]}", flush=True)


if __name__ == "__main__":
    run_recorded(main, __file__)
