"""Training the surrogate of eq. (1): warm-up on real data, then a fully auto-regressive rollout.

For each window of the training sessions, starting at row s:
  1. warm-up: h = filter(o_s .. o_{s+N_i-2}, a_s .. a_{s+N_i-2}) with real observations, without gradient
     (the state is detached);
  2. rollout: from the real o_{s+N_i-1}, predict o_{s+N_i} .. o_{s+N_i+N_p-1} auto-regressively, each prediction
     fed back, under the logged actions;
  3. loss = mean over steps and batch of sum_c w_c (o_hat_c - o_c)^2 on the denormalised predictions.
     The authors weighted motor lengths 0.8 /mm^2, motor velocities 0.08 /(mm/s)^2, position 0.0015 /mm^2 and the
     rotation vector 12 /rad^2; on this robot that loss is dominated by the motor lengths and the tip position is
     learned poorly, so the defaults here weight the pose more (position 0.05 /mm^2, rotation 160 /rad^2, so that
     1 deg weighs like 1 mm; motor lengths 0.5, velocities 0.01). Pass the authors' values to compare.
Adam, gradient clipping, validation on held-out sessions, the best validation checkpoint kept. Every
`checkpoint_every` iterations the full training state (weights, optimiser, RNG states, history) is saved
atomically to `<out>.last.pt`, and a new call with the same configuration resumes from it.
"""
from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from . import __version__, checkpoint, checks, data
from .atomic import exclusive
from .robot import OBS_SLICES
from .surrogate import Surrogate, SurrogateConfig, load, save

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SurrogateTrainConfig:
    """How the surrogate of eq. (1) is trained; the defaults are the shipped surrogate's."""

    iterations: int = 2500  # Adam steps
    batch_size: int = 64  # windows per step
    warmup_steps: int = 50  # N_i, real steps before the prediction starts
    rollout_steps: int = 50  # auto-regressive steps in the loss
    lr: float = 2e-3  # Adam's learning rate at the start
    lr_final: float = 1e-4  # cosine decay to this learning rate
    weight_decay: float = 3e-4  # Adam's weight decay (the authors' value)
    grad_clip: float = 2.0  # gradient norm clip
    val_every: int = 250  # iterations between validations (the best one is kept)
    val_windows: int = 192  # held-out windows per validation
    checkpoint_every: int = 250  # iterations between resumable training states
    seed: int = 0  # seeds the initial weights and the windows
    split_seed: int = 0  # seed of data.split_sessions
    weight_motor: float = 0.5  # loss weight of motor lengths, 1/mm^2 (authors: 0.8)
    weight_velocity: float = 0.01  # loss weight of motor velocities, 1/(mm/s)^2 (authors: 0.08)
    weight_position: float = 0.05  # loss weight of tip position, 1/mm^2 (authors: 0.0015)
    weight_rotation: float = 160.0  # loss weight of the rotation vector, 1/rad^2 (authors: 12)

    def __post_init__(self):
        checks.counts(self, {"iterations": 1, "batch_size": 1, "warmup_steps": 2, "rollout_steps": 1, "val_every": 1,
                             "val_windows": 1, "checkpoint_every": 1, "seed": 0, "split_seed": 0})
        checks.nonnegative(self, ("lr", "lr_final", "weight_decay", "grad_clip", "weight_motor", "weight_velocity",
                                  "weight_position", "weight_rotation"))
        checks.positive(self, ("lr", "grad_clip"))

    def loss_weights(self) -> torch.Tensor:
        w = torch.empty(24)
        w[OBS_SLICES["motor_mm"]] = self.weight_motor
        w[OBS_SLICES["motor_velocity_mm_s"]] = self.weight_velocity
        w[OBS_SLICES["position_mm"]] = self.weight_position
        w[OBS_SLICES["rotvec_rad"]] = self.weight_rotation
        return w


def last_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".last.pt")


def rollout_loss(model: Surrogate, obs: torch.Tensor, act: torch.Tensor, warmup: int, weights: torch.Tensor):
    """Weighted MSE of the auto-regressive prediction. obs (B, N_i + N_p, 24), act (B, N_i - 1 + N_p, 9).
    Returns (loss, predictions (B, N_p, 24))."""
    with torch.no_grad():
        h = model.filter(obs[:, : warmup - 1], act[:, : warmup - 1])
    preds, _ = model.rollout(h, obs[:, warmup - 1], act[:, warmup - 1:])
    loss = ((preds - obs[:, warmup:]) ** 2 * weights).sum(-1).mean()
    return loss, preds


def _gather(tensor: torch.Tensor, starts: np.ndarray, length: int) -> torch.Tensor:
    idx = torch.as_tensor(starts, device=tensor.device)[:, None] + torch.arange(length, device=tensor.device)
    return tensor[idx]


def train(dataset: data.Dataset, model_config: SurrogateConfig, cfg: SurrogateTrainConfig, out, *,
          resume: bool = True, stop_after: int | None = None, device="cpu", progress: bool = True) -> tuple[Surrogate, dict]:
    """Train (or resume training) and keep the best validation checkpoint at `out`. One writer per `out`
    (`atomic.exclusive`): a second training to the same file is refused while this one runs.

    stop_after: leave after this many iterations of this call (the training state is saved, as if interrupted;
    the next call resumes). Returns (the best model so far, or the current one when stopped early; history).
    """
    with exclusive(out):
        return _train(dataset, model_config, cfg, out, resume=resume, stop_after=stop_after, device=device,
                      progress=progress)


def _train(dataset: data.Dataset, model_config: SurrogateConfig, cfg: SurrogateTrainConfig, out, *,
           resume: bool, stop_after: int | None, device, progress: bool) -> tuple[Surrogate, dict]:
    out = Path(out)
    split = data.split_sessions(dataset.session_ids, seed=cfg.split_seed)
    norm = data.normalization(dataset, split["train"])
    torch.manual_seed(cfg.seed)
    model = Surrogate(model_config, norm).to(device)
    optimiser = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=cfg.iterations, eta_min=cfg.lr_final)
    rng = np.random.default_rng(cfg.seed)
    history = {"iteration": [], "train_loss": [], "val_iteration": [], "val_loss": [], "val_pos_mm": [], "seconds": 0.0}
    start, best = 0, float("inf")
    configs = {"model": asdict(model_config), "train": asdict(cfg)}
    provenance = {"dataset": dataset.fingerprint()}
    if resume and last_path(out).exists():
        state = checkpoint.load(last_path(out), "tdcr_lite.surrogate", 1)
        start, best, history = checkpoint.restore_training(last_path(out), state, configs, model, optimiser, schedule,
                                                           rng, provenance)
        logger.info(f"resuming {out} at iteration {start}")

    length = cfg.warmup_steps + cfg.rollout_steps
    obs_all = torch.as_tensor(dataset.obs, device=device)
    act_all = torch.as_tensor(dataset.action, device=device)
    train_starts = data.window_starts(dataset, split["train"], length)
    val_starts = data.window_starts(dataset, split["val"], length)
    val_starts = val_starts[np.linspace(0, len(val_starts) - 1, cfg.val_windows).astype(int)]  # fixed, spread out
    weights = cfg.loss_weights().to(device)
    pos = OBS_SLICES["position_mm"]

    def validate() -> tuple[float, float]:
        model.eval()
        with torch.no_grad():
            loss, preds = rollout_loss(model, _gather(obs_all, val_starts, length),
                                       _gather(act_all, val_starts, length - 1), cfg.warmup_steps, weights)
            target = _gather(obs_all, val_starts + cfg.warmup_steps, cfg.rollout_steps)
            err = (preds[..., pos] - target[..., pos]).norm(dim=-1).mean()
        model.train()
        return float(loss), float(err)

    meta = {"split": split, "train_config": asdict(cfg), "dataset": dataset.meta.get("command", ""),
            "dataset_obs_sha256": dataset.meta.get("sha256", {}).get("obs"), "tdcr_lite_version": __version__}

    def train_state(iteration):
        return checkpoint.training_state(iteration, best, history, configs, optimiser, schedule, rng, provenance)

    model.train()
    t0 = time.perf_counter() - history["seconds"]
    bar = tqdm(range(start, cfg.iterations), initial=start, total=cfg.iterations, disable=not progress,
               desc="surrogate", unit="it")
    for it in bar:
        starts = rng.choice(train_starts, cfg.batch_size)
        loss, _ = rollout_loss(model, _gather(obs_all, starts, length), _gather(act_all, starts, length - 1),
                               cfg.warmup_steps, weights)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        optimiser.step()
        schedule.step()
        history["iteration"].append(it + 1)
        history["train_loss"].append(float(loss.detach()))
        done = it + 1
        if done % cfg.val_every == 0 or done == cfg.iterations:
            val_loss, val_pos = validate()
            history["val_iteration"].append(done)
            history["val_loss"].append(val_loss)
            history["val_pos_mm"].append(val_pos)
            bar.set_postfix(val_loss=f"{val_loss:.3f}", val_pos_mm=f"{val_pos:.2f}")
            if val_loss < best:
                best = val_loss
                history["best_iteration"] = done
                save(out, model, meta={**meta, "iteration": done, "val_loss": val_loss, "val_pos_mm": val_pos})
        interrupted = stop_after is not None and done - start >= stop_after and done < cfg.iterations
        if done % cfg.checkpoint_every == 0 or done == cfg.iterations or interrupted:
            history["seconds"] = time.perf_counter() - t0
            save(last_path(out), model, train_state=train_state(done), meta=meta)
        if interrupted:
            bar.close()
            return model.eval(), history
    history["seconds"] = time.perf_counter() - t0
    best_model, _ = load(out, device=device)
    return best_model, history
