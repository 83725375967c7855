"""Training the tracking policy through the frozen surrogate (eq. 7-10), in one loop.

    for each iteration:
        windows  <- B windows of the training sessions            (`make_window`)
                    N_i real steps warm the surrogate state up; the references are the base path (the measured
                    future poses, or the commanded references of the data), augmented (section III) or not
        J        <- eq. (7) over an N_p-step rollout of the policy and the frozen surrogate   (`bptt.rollout`)
        mu       <- Adam step on dJ/dmu, the gradient norm clipped                           # eq. (10)
        every val_every: J on fixed validation windows; keep the best policy at `out`
        every checkpoint_every: the whole training state at `<out>.last.pt` (a new call resumes from it)

Training runs in float32; deployment on the robot (`deployment`) runs the same weights in float64. A run's
bookkeeping (its weights, optimiser, RNG, record and files) is a `Run`, so a wrapper that trains several policies
at once (the studies' seed stack) keeps each one's exactly as `train` does.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from . import __version__, bptt, checkpoint, checks, data
from .atomic import exclusive
from .augmentation import AugmentationConfig, augment
from .policy import FORMAT, FORMAT_VERSION, Policy, PolicyConfig, load_policy, save_policy
from .robot import POSE_SLICE
from .surrogate import Surrogate

logger = logging.getLogger(__name__)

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
        checks.counts(self, {"iterations": 1, "batch_size": 1, "warmup_steps": 2, "horizon_steps": 1, "val_every": 1,
                             "val_windows": 1, "checkpoint_every": 1, "seed": 0, "split_seed": 0})
        checks.nonnegative(self, ("lr", "lr_final", "weight_decay", "grad_clip", "position_weight", "rotation_weight",
                                  "action_weight", "discount", "motion_weight"))
        checks.positive(self, ("lr", "grad_clip"))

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
          resume: bool = True, stop_after: int | None = None, progress: bool = True):
    """Train (or resume) a policy through the frozen surrogate; keep the best validation policy at `out`. One
    writer per `out` (`atomic.exclusive`): a second training to the same file is refused while this one runs.
    stop_after: stop (resumable) after this many iterations of this call. Returns (the best policy, its training
    history)."""
    out = Path(out)
    with exclusive(out):
        surrogate = bptt.frozen(surrogate)
        run = begin(dataset, surrogate, policy_config, cfg, out, resume=resume)
        policy, weights = run.policy, cfg.weights()
        policy.train()
        bar = tqdm(range(run.start, cfg.iterations), initial=run.start, total=cfg.iterations, disable=not progress,
                   desc="policy")
        for it in bar:
            window = make_window(dataset, run.rng.choice(run.train_starts, cfg.batch_size), cfg,
                                 policy_config.lookahead, policy_config.position_only,
                                 seed=int(run.rng.integers(2**31)))
            objective = bptt.rollout(policy, surrogate, window, cfg.horizon_steps, weights).objective  # eq. (7)
            run.opt.zero_grad(set_to_none=True)
            objective.backward()
            run.clip(it, objective)
            run.opt.step()  # eq. (10)
            run.sched.step()
            done = it + 1
            run.record(done, objective)
            if run.validates(done):
                policy.eval()
                with torch.no_grad():
                    val = bptt.rollout(policy, surrogate, run.val_window, cfg.horizon_steps, weights).objective
                policy.train()
                run.validated(done, float(val))
                bar.set_postfix(val=f"{float(val):.3f}")
            if run.saves(done, stop_after):
                run.save_state(done)
            if run.interrupted(done, stop_after):
                bar.close()
                return policy.eval(), run.history
        return run.finish()


@dataclass
class Run:
    """One policy's training in progress: its configuration, output, weights, optimiser, schedule, RNG, record,
    the windows it samples from, and the metadata its checkpoints carry."""

    cfg: PolicyTrainConfig
    out: Path
    policy: Policy
    opt: torch.optim.Optimizer
    sched: object
    rng: np.random.Generator
    history: dict
    start: int  # the iteration it resumes at (0: a fresh run)
    best: float  # the best validation objective so far
    config_record: dict
    provenance: dict  # {what: digest} of the inputs (`checkpoint.restore_training` checks them)
    meta: dict  # what each checkpoint's meta records
    train_starts: np.ndarray  # the rows training windows start at
    val_window: bptt.Window  # the fixed validation windows
    t0: float = 0.0

    def clip(self, it: int, objective: torch.Tensor) -> None:
        """Clip the gradient norm; stop (TrainingDiverged) before the weights take in a non-finite step."""
        grad_norm = torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.cfg.grad_clip)
        if not (torch.isfinite(objective) and torch.isfinite(grad_norm)):
            raise TrainingDiverged(f"{self.out}: training diverged at iteration {it + 1} (objective "
                                   f"{float(objective.detach()):g}, gradient norm {float(grad_norm):g}); no "
                                   "checkpoint written by this step")

    def record(self, done: int, objective: torch.Tensor) -> None:
        self.history["iteration"].append(done)
        self.history["train_objective"].append(float(objective.detach()))

    def validates(self, done: int) -> bool:
        return done % self.cfg.val_every == 0 or done == self.cfg.iterations

    def validated(self, done: int, val: float) -> None:
        """Record a validation objective; keep the policy at `out` when it is the best so far."""
        if not math.isfinite(val):
            raise TrainingDiverged(f"{self.out}: validation objective {val:g} at iteration {done}: training diverged")
        self.history["val_iteration"].append(done)
        self.history["val_objective"].append(val)
        if val < self.best:
            self.best = val
            self.history["best_iteration"] = done
            save_policy(self.out, self.policy, meta={**self.meta, "iteration": done, "val_objective": val})

    def interrupted(self, done: int, stop_after: int | None) -> bool:
        return stop_after is not None and done - self.start >= stop_after and done < self.cfg.iterations

    def saves(self, done: int, stop_after: int | None) -> bool:
        return (done % self.cfg.checkpoint_every == 0 or done == self.cfg.iterations
                or self.interrupted(done, stop_after))

    def save_state(self, done: int) -> None:
        """The whole training state at `<out>.last.pt`, from which a new call resumes."""
        self.history["seconds"] = time.perf_counter() - self.t0
        save_policy(last_path(self.out), self.policy, meta=self.meta,
                    train_state=checkpoint.training_state(done, self.best, self.history, self.config_record,
                                                          self.opt, self.sched, self.rng, self.provenance))

    def finish(self) -> tuple:
        """(the best policy, the history) of a finished run; the run's length and time recorded in the best
        checkpoint, which was written mid-run."""
        self.history["seconds"] = time.perf_counter() - self.t0
        best_policy, payload = load_policy(self.out)
        save_policy(self.out, best_policy, meta={**payload["meta"], "iterations_total": self.cfg.iterations,
                                                 "training_seconds": self.history["seconds"]})
        return best_policy, self.history


def begin(dataset: data.Dataset, surrogate: Surrogate, policy_config: PolicyConfig, cfg: PolicyTrainConfig, out, *,
          resume: bool, meta: dict | None = None) -> Run:
    """A run's initial weights from cfg.seed, or its saved training state at `out`'s last path (resume), and the
    windows it trains and validates on. surrogate: frozen (`bptt.frozen`). meta: more for its checkpoints' meta."""
    out = Path(out)
    split = data.split_sessions(dataset.session_ids, seed=cfg.split_seed)
    norm = data.normalization(dataset, split["train"])
    provenance = {"dataset": dataset.fingerprint(), "surrogate": checkpoint.state_digest(surrogate.state_dict())}
    torch.manual_seed(cfg.seed)
    policy = Policy(policy_config, norm)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.iterations, eta_min=cfg.lr_final)
    rng = np.random.default_rng(cfg.seed)
    history = {"iteration": [], "train_objective": [], "val_iteration": [], "val_objective": [], "seconds": 0.0}
    first, best = 0, float("inf")
    config_record = {"policy": asdict(policy_config), "train": asdict(cfg)}
    if resume and last_path(out).exists():
        state = checkpoint.load(last_path(out), FORMAT, FORMAT_VERSION)
        first, best, history = checkpoint.restore_training(last_path(out), state, config_record, policy, opt, sched,
                                                           rng, provenance)
        logger.info(f"resuming {out} at iteration {first}")
    train_starts, val_window = training_windows(dataset, split, cfg, policy_config)
    run_meta = {"split": split, "configs": config_record, "tdcr_lite_version": __version__,
                "dataset_obs_sha256": dataset.meta.get("sha256", {}).get("obs"),
                "surrogate": {"config": asdict(surrogate.config), "sha256": provenance["surrogate"]},  # deployment's
                **(meta or {})}
    run = Run(cfg, out, policy, opt, sched, rng, history, first, best, config_record, provenance, run_meta,
              train_starts, val_window)
    run.t0 = time.perf_counter() - history["seconds"]
    return run
