"""Training the tracking policy through the frozen surrogate (eq. 7-10): one policy, or one per seed as a stack.

Each iteration: sample windows from the training sessions; warm up the surrogate state on N_i real steps; build
the references from the base path (the measured future poses, or the commanded references the data were collected
with), augmented (section III) or not; roll the
policy and the surrogate out for N_p steps (`bptt.rollout`) and step Adam on the gradient of eq. (10). The best
policy on held-out validation windows is kept; the full training state is saved every `checkpoint_every`
iterations to `<out>.last.pt`, from which a new call with the same configuration resumes. Training runs in
float32; deployment on the robot (`deployment`) runs the same weights in float64.

`train_seeds` trains one policy per seed together: their windows are one batch through the surrogate and their
policies one batched network (`policy_stack`), while each keeps its own draws, optimiser and checkpoint.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from . import __version__, bptt, checkpoint, data
from .atomic import exclusive
from .augmentation import AugmentationConfig, augment
from .policy import FORMAT, FORMAT_VERSION, Policy, PolicyConfig, load_policy, save_policy
from .policy_stack import PolicyStack
from .robot import POSE_SLICE
from .surrogate import Surrogate

REFERENCE_BASES = ("measured", "commanded")
# Training runs in float32, whose rounding differs between CPU kernel paths. A float32 training step stays within
# this relative distance of the same step computed in float64: ten times the largest gap measured between the
# shipped augmented configuration's first step in float32 and in float64 (objective 4.2e-8, gradient 1.2e-6
# relative), on torch's native AVX2 and portable kernels, with and without MKL's reproducible mode
# (`tests/test_repeatability.py`, which prints the gap when it fails). A retrain on another CPU departs from the
# shipped run by about that much per step, and the steps compound (`python benchmarks/cross_kernel.py
# --training-iterations 100`).
TRAINING_STEP_TOLERANCE = 1.2e-5


@dataclass(frozen=True)
class PolicyTrainConfig:
    """How a policy is trained. Defaults are the paper's values where it gives them (N_p, the augmentation) and the
    authors' code's otherwise (the eq. (9) weights, `bptt.CostWeights`' defaults), so `PolicyTrainConfig()` is the
    paper's method, not the shipped configuration (`tdcr_lite.paper.config`): at the authors' alpha = 10/9 the
    tuning figure eight is tracked at 72 mm against 6.95 mm at the shipped 0.001111
    (figures/action_weight_tuning.json)."""

    iterations: int = 600  # Adam steps (a CPU budget; the paper trains far longer)
    batch_size: int = 32  # windows per step (a CPU budget; the authors: 256)
    warmup_steps: int = 50  # N_i, real steps that warm up the surrogate state
    horizon_steps: int = 250  # N_p, the paper's rollout horizon, steps
    augment: bool = True  # section III on, or the base path itself as reference
    reference: str = "measured"  # the base path: the measured future poses (the paper's augmented policy) or the
    #   commanded references the data were collected with ("commanded": the paper's "Dataset Ref" baseline)
    augmentation: AugmentationConfig = field(default_factory=AugmentationConfig)  # section III, the paper's values
    lr: float = 1e-3  # Adam's learning rate at the start
    lr_final: float = 1e-4  # cosine decay to this learning rate
    weight_decay: float = 0.0  # Adam's weight decay
    grad_clip: float = 1.0  # gradient norm clip
    val_every: int = 100  # iterations between validations (the best one is kept)
    val_windows: int = 64  # held-out windows per validation
    checkpoint_every: int = 100  # iterations between resumable training states
    seed: int = 0  # seeds the initial weights, the windows and the augmentation
    split_seed: int = 0  # seed of data.split_sessions
    # eq. (7) and (9): the fields of bptt.CostWeights, whose defaults (and units) they take
    position_weight: float = bptt.CostWeights.position  # w_p, 1/mm^2
    rotation_weight: float = bptt.CostWeights.rotation  # w_R, 1/rad^2
    action_weight: float = bptt.CostWeights.action  # alpha, 1/(mm/s)^2
    discount: float = bptt.CostWeights.discount  # lambda of eq. (7)
    motion_weight: float = bptt.CostWeights.motion  # beta, 1/(mm/s)^2: beta |a|^2, not in the paper

    def __post_init__(self):
        if self.reference not in REFERENCE_BASES:
            raise ValueError(f"PolicyTrainConfig.reference: expected one of {REFERENCE_BASES}, got {self.reference!r}")
        counts = {"iterations": 1, "batch_size": 1, "warmup_steps": 2, "horizon_steps": 1, "val_every": 1,
                  "val_windows": 1, "checkpoint_every": 1}
        for name, least in counts.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"PolicyTrainConfig.{name}: expected an integer >= {least}, got {value!r}")
        for name in ("lr", "lr_final", "weight_decay", "grad_clip", "position_weight", "rotation_weight",
                     "action_weight", "discount", "motion_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"PolicyTrainConfig.{name}: expected a finite number >= 0, got {value!r}")
        if self.lr <= 0 or self.grad_clip <= 0:
            raise ValueError(f"PolicyTrainConfig: lr and grad_clip must be > 0, got {self.lr!r} and {self.grad_clip!r}")

    def weights(self) -> bptt.CostWeights:
        return bptt.CostWeights(self.position_weight, self.rotation_weight, self.action_weight, self.discount,
                                self.motion_weight)


class TrainingDiverged(ValueError):
    """A non-finite objective or gradient: the run stops, and the checkpoints it had written stay as they were."""


def last_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".last.pt")


def reference_frames(dataset: data.Dataset, starts: np.ndarray, n_warmup: int, n_frames: int, base: str,
                     device="cpu") -> torch.Tensor:
    """The base path of windows at rows `starts` (B, 1 + n_frames, 6) float64: frame 0 is T_t, the target of o_t
    (the last warm-up observation), frame k its k-th successor. base "measured": the measured poses of
    o_t, o_{t+1}, ...; "commanded": the commanded references logged with them (reference row r is the target of
    obs row r + 1)."""
    rows = np.asarray(starts)[:, None] + n_warmup - 1 + np.arange(1 + n_frames)  # rows of o_t, o_{t+1}, ...
    if base == "measured":
        frames = dataset.obs[rows][..., POSE_SLICE]
    elif base == "commanded":
        frames = dataset.reference[rows - 1]
    else:
        raise ValueError(f"reference base: expected one of {REFERENCE_BASES}, got {base!r}")
    return torch.as_tensor(frames, dtype=torch.float64, device=device)


def make_window(dataset: data.Dataset, starts: np.ndarray, cfg: PolicyTrainConfig, lookahead: int,
                position_only: bool, seed: int, device="cpu") -> bptt.Window:
    """Windows at rows `starts`: N_i real steps, then N_p + N_r - 1 reference frames from cfg.reference's base
    path, augmented (section III) or not."""
    n_frames = cfg.horizon_steps + lookahead - 1
    window = bptt.window_at(dataset, starts, cfg.warmup_steps, n_frames, device=device)
    base = reference_frames(dataset, starts, cfg.warmup_steps, n_frames, cfg.reference, device)
    references = augment(base, cfg.augmentation, seed=seed)[0] if cfg.augment else base[:, 1:]
    window.references = references.to(window.obs.dtype)
    if position_only:
        window.references = window.references[..., :3]
    return window


def training_windows(dataset: data.Dataset, split: dict, cfg: PolicyTrainConfig, policy_config: PolicyConfig):
    """(the rows training windows start at (the training sessions'), the fixed validation window (cfg.val_windows
    spread over the validation sessions, its augmentation seeded once))."""
    length = cfg.warmup_steps + cfg.horizon_steps + policy_config.lookahead
    train_starts = data.window_starts(dataset, split["train"], length)
    val_starts = data.window_starts(dataset, split["val"], length)
    val_starts = val_starts[np.linspace(0, len(val_starts) - 1, cfg.val_windows).astype(int)]
    return train_starts, make_window(dataset, val_starts, cfg, policy_config.lookahead, policy_config.position_only,
                                     seed=12345)


def train(dataset: data.Dataset, surrogate: Surrogate, policy_config: PolicyConfig, cfg: PolicyTrainConfig, out, *,
          resume: bool = True, stop_after: int | None = None, progress: bool = True, log=print):
    """Train (or resume) a policy through the frozen surrogate; keep the best validation policy at `out`. One
    writer per `out` (`atomic.exclusive`): a second training to the same file is refused while this one runs.
    Returns (the best policy, its training history)."""
    return train_seeds(dataset, surrogate, policy_config, cfg, [cfg.seed], [out], resume=resume,
                       stop_after=stop_after, progress=progress, log=log)[0]


def train_seeds(dataset: data.Dataset, surrogate: Surrogate, policy_config: PolicyConfig, cfg: PolicyTrainConfig,
                seeds, outs, *, resume: bool = True, stop_after: int | None = None, progress: bool = True,
                log=print) -> list:
    """Train (or resume) one policy per seed together, as one stack (`policy_stack.PolicyStack`): member k is
    `train` with cfg.seed = seeds[k] writing outs[k], in the same checkpoint format, with its own initial weights,
    windows, augmentation draws, optimiser and clipping; only the forward and backward passes are shared. A single
    seed runs the plain policy, exactly `train`. Every member must resume from the same iteration (or be
    finished). Returns [(best policy, history)] in the order of seeds."""
    seeds, outs = [int(s) for s in seeds], [Path(o) for o in outs]
    if not seeds or len(seeds) != len(outs):
        raise ValueError(f"seeds, outs: expected one output per seed, got {len(seeds)} seeds and {len(outs)} outputs")
    if len(set(seeds)) != len(seeds) or len({o.resolve() for o in outs}) != len(outs):
        raise ValueError(f"seeds {seeds}, outs: each seed and each output must appear once")
    with contextlib.ExitStack() as held:
        for out in outs:
            held.enter_context(exclusive(out))
        return _train([dataclasses.replace(cfg, seed=s) for s in seeds], dataset, surrogate, policy_config, outs,
                      resume=resume, stop_after=stop_after, progress=progress, log=log)


@dataclass
class _Member:
    """One policy in training: its configuration, output, weights, optimiser, schedule, RNG and record."""

    cfg: PolicyTrainConfig
    out: Path
    policy: Policy
    opt: torch.optim.Optimizer
    sched: object
    rng: np.random.Generator
    history: dict
    start: int
    best: float
    config_record: dict
    t0: float = 0.0


def _member(cfg: PolicyTrainConfig, out: Path, policy_config: PolicyConfig, norm: data.Normalization,
            provenance: dict, resume: bool, log) -> _Member:
    """A member's initial weights from its seed, or its saved training state at `out`'s last path."""
    torch.manual_seed(cfg.seed)
    policy = Policy(policy_config, norm)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.iterations, eta_min=cfg.lr_final)
    rng = np.random.default_rng(cfg.seed)
    history = {"iteration": [], "train_objective": [], "val_iteration": [], "val_objective": [], "seconds": 0.0}
    start, best = 0, float("inf")
    config_record = {"policy": asdict(policy_config), "train": asdict(cfg)}
    if resume and last_path(out).exists():
        state = checkpoint.load(last_path(out), FORMAT, FORMAT_VERSION)
        start, best, history = checkpoint.restore_training(last_path(out), state, config_record, policy, opt, sched,
                                                           rng, provenance)
        log(f"resuming {out} at iteration {start}")
    return _Member(cfg, out, policy, opt, sched, rng, history, start, best, config_record)


def _joined(windows: list) -> bptt.Window:
    """The members' windows as one batch, member k's rows after member k - 1's."""
    if len(windows) == 1:
        return windows[0]
    return bptt.Window(*(torch.cat(parts) for parts in zip(*((w.obs, w.actions, w.references) for w in windows))))


def _objectives(roll: bptt.Rollout, k: int, discount: float) -> list:
    """Eq. (7) per member from a stacked rollout's costs (k*B, N_p); one member: the rollout's own objective."""
    if k == 1:
        return [roll.objective]
    return list(bptt.objective(roll.costs.reshape(k, -1, roll.costs.shape[-1]), discount))


def _train(cfgs: list, dataset: data.Dataset, surrogate: Surrogate, policy_config: PolicyConfig, outs: list, *,
           resume: bool, stop_after: int | None, progress: bool, log) -> list:
    """`train_seeds` with the outputs held: cfgs differ only in their seed."""
    cfg = cfgs[0]
    surrogate = bptt.frozen(surrogate)
    split = data.split_sessions(dataset.session_ids, seed=cfg.split_seed)
    norm = data.normalization(dataset, split["train"])
    provenance = {"dataset": dataset.fingerprint(), "surrogate": checkpoint.state_digest(surrogate.state_dict())}
    members = [_member(c, out, policy_config, norm, provenance, resume, log) for c, out in zip(cfgs, outs)]
    running = [m for m in members if m.start < cfg.iterations]
    if len({m.start for m in running}) > 1:
        raise ValueError("resume: the members' saved states are at iterations "
                         + ", ".join(f"{last_path(m.out)} {m.start}" for m in running)
                         + "; a stack resumes together: train them one at a time, or start afresh (resume=False)")
    train_starts, val_window = training_windows(dataset, split, cfg, policy_config)
    weights = cfg.weights()
    stack_meta = {"stack_seeds": [c.seed for c in cfgs]} if len(cfgs) > 1 else {}
    metas = [{"split": split, "configs": m.config_record, "tdcr_lite_version": __version__,
              "dataset_obs_sha256": dataset.meta.get("sha256", {}).get("obs"),
              "surrogate": {"config": asdict(surrogate.config), "sha256": provenance["surrogate"]},  # deployment's
              **stack_meta} for m in running]
    for m in members:
        m.t0 = time.perf_counter() - m.history["seconds"]
    if running:
        net = running[0].policy if len(running) == 1 else PolicyStack([m.policy for m in running])
        if _loop(running, metas, net, dataset, surrogate, train_starts, _joined([val_window] * len(running)),
                 weights, provenance, stop_after, progress):  # interrupted: resumable, not finished
            return [(m.policy.eval(), m.history) for m in members]
    out = []
    for m in members:
        m.history["seconds"] = time.perf_counter() - m.t0
        best_policy, payload = load_policy(m.out)
        # the best checkpoint was written mid-run: record the finished run's length and time in it
        save_policy(m.out, best_policy, meta={**payload["meta"], "iterations_total": cfg.iterations,
                                              "training_seconds": m.history["seconds"]})
        out.append((best_policy, m.history))
    return out


def _loop(members: list, metas: list, net, dataset, surrogate, train_starts, val_window, weights, provenance: dict,
          stop_after: int | None, progress: bool) -> bool:
    """The iterations every member in `members` still has (they start at the same one): sample each member's
    windows, roll the policies and the surrogate out as one batch, step each member's own optimiser; the best
    validation policy and the training state saved per member. Returns whether stop_after interrupted it."""
    cfg, k = members[0].cfg, len(members)
    start, lookahead, position_only = members[0].start, net.config.lookahead, net.config.position_only
    net.train()
    bar = tqdm(range(start, cfg.iterations), initial=start, total=cfg.iterations, disable=not progress, desc="policy")
    for it in bar:
        windows = [make_window(dataset, m.rng.choice(train_starts, cfg.batch_size), m.cfg, lookahead, position_only,
                               seed=int(m.rng.integers(2**31))) for m in members]
        if k > 1:
            net.bind()
        objectives = _objectives(bptt.rollout(net, surrogate, _joined(windows), cfg.horizon_steps, weights), k,
                                 weights.discount)
        for m in members:
            m.opt.zero_grad(set_to_none=True)
        (objectives[0] if k == 1 else torch.stack(objectives).sum()).backward()  # members share no weight
        for m, objective in zip(members, objectives):
            grad_norm = torch.nn.utils.clip_grad_norm_(m.policy.parameters(), cfg.grad_clip)
            if not (torch.isfinite(objective) and torch.isfinite(grad_norm)):  # stop before the weights take it in
                raise TrainingDiverged(f"{m.out}: training diverged at iteration {it + 1} (objective "
                                       f"{float(objective.detach()):g}, gradient norm {float(grad_norm):g}); no "
                                       "checkpoint written by this step")
        done = it + 1
        for m, objective in zip(members, objectives):
            m.opt.step()
            m.sched.step()
            m.history["iteration"].append(done)
            m.history["train_objective"].append(float(objective.detach()))
        if done % cfg.val_every == 0 or done == cfg.iterations:
            net.eval()
            if k > 1:
                net.bind()
            with torch.no_grad():
                vals = [float(v) for v in _objectives(bptt.rollout(net, surrogate, val_window, cfg.horizon_steps,
                                                                   weights), k, weights.discount)]
            net.train()
            for m, meta, val in zip(members, metas, vals):
                if not math.isfinite(val):
                    raise TrainingDiverged(f"{m.out}: validation objective {val:g} at iteration {done}: training "
                                           "diverged")
                m.history["val_iteration"].append(done)
                m.history["val_objective"].append(val)
                if val < m.best:
                    m.best = val
                    m.history["best_iteration"] = done
                    save_policy(m.out, m.policy, meta={**meta, "iteration": done, "val_objective": val})
            bar.set_postfix(val=f"{min(vals):.3f}")
        interrupted = stop_after is not None and done - start >= stop_after and done < cfg.iterations
        if done % cfg.checkpoint_every == 0 or done == cfg.iterations or interrupted:
            for m, meta in zip(members, metas):
                m.history["seconds"] = time.perf_counter() - m.t0
                save_policy(last_path(m.out), m.policy, meta=meta,
                            train_state=checkpoint.training_state(done, m.best, m.history, m.config_record, m.opt,
                                                                  m.sched, m.rng, provenance))
        if interrupted:
            bar.close()
            return True
    return False
