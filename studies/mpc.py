"""Sampling-based model predictive control (MPPI), and the deployable variant that plans through the surrogate.

MPPI (model predictive path integral) keeps a plan U (B, H, 9) of absolute actions, mm/s. At each control step it
samples K sequences around it, U_k = U + sigma eps_k with eps_k smooth in time (a straight line between two random
knots at the plan's start and end: white noise per step would be all jitter), the first one U itself, each through
the action constraint; scores each over the horizon with the pose part of the policies' eq. (9),
J_k = sum_i w_p |p_i - p*_i|^2 + w_R d(R_i, R*_i)^2 (alpha |Delta a|^2 too if weights.action > 0); weights them
w_k = softmax(-(J_k - min J) / (temperature x (max J - min J))), the temperature relative to the spread of the
costs; U <- sum_k w_k U_k, repeated `iterations` times; applies U[0] and shifts the plan by one step to warm-start
the next. What the sequences are scored on is the model: `oracle.OracleController` plays them on exact copies of the
true robot (privileged, a floor); `SurrogateMPCController` here plays them on the learned surrogate from its
estimated state (deployable: it reads only o_t and a_{t-1}, like a policy).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from tdcr_lite.bptt import CostWeights, step_cost
from tdcr_lite.deployment import StateEstimator
from tdcr_lite.runtime import EVAL_DTYPE, for_evaluation
from tdcr_lite.surrogate import Surrogate


@dataclass(frozen=True)
class MPPIConfig:
    horizon_steps: int = 50  # H, steps planned ahead (1 s: longer than the robot's lag, or actions show no effect)
    samples: int = 32  # K, action sequences tried per step
    iterations: int = 1  # MPPI refinements per step
    noise_mm_s: float = 6.0  # sigma of the sampled action perturbations, mm/s
    temperature: float = 0.1  # of the softmax over the sequences' costs, relative to their spread
    weights: CostWeights = CostWeights(action=0.0)  # eq. (9)'s pose terms, the shipped policies' weights
    seed: int = 0  # of the sampled perturbations

    def __post_init__(self):
        if min(self.horizon_steps, self.samples, self.iterations) < 1 or self.noise_mm_s < 0 or self.temperature <= 0:
            raise ValueError("MPPIConfig: horizon_steps, samples, iterations >= 1, noise_mm_s >= 0 and "
                             "temperature > 0 required")


def horizon_targets(reference: torch.Tensor, t: int, cfg: MPPIConfig, batch: int, **like) -> torch.Tensor:
    """The reference poses of steps t .. t + H - 1 (the end repeated), one copy per sample: (B K, H, 6)."""
    ref = reference if reference.ndim == 3 else reference[None].expand(batch, -1, -1)
    idx = torch.clamp(torch.arange(t, t + cfg.horizon_steps), max=ref.shape[1] - 1)
    return ref[:, idx].to(**like).repeat_interleave(cfg.samples, 0)


def sample_sequences(plan: torch.Tensor, cfg: MPPIConfig, generator: torch.Generator,
                     max_speed_mm_s: float) -> torch.Tensor:
    """K constrained sequences around the plan (B, H, 9), the plan itself first: (B K, H, 9) mm/s."""
    batch, h, _ = plan.shape
    ramp = torch.linspace(0, 1, h, dtype=plan.dtype, device=plan.device)[:, None]
    knots = torch.randn(batch, cfg.samples, 2, 9, generator=generator, dtype=plan.dtype, device=plan.device)
    eps = knots[:, :, :1] + (knots[:, :, 1:] - knots[:, :, :1]) * ramp  # (B, K, H, 9), smooth in time
    eps[:, 0] = 0  # the current plan is always one of the candidates
    return constrain_action(plan[:, None] + cfg.noise_mm_s * eps, max_speed_mm_s).reshape(batch * cfg.samples, h, 9)


def refine(sequences: torch.Tensor, cost: torch.Tensor, cfg: MPPIConfig) -> torch.Tensor:
    """The cost-weighted mean of the sequences (B K, H, 9) with costs (B K,): the new plan (B, H, 9)."""
    cost = cost.reshape(-1, cfg.samples)
    low, high = cost.min(1, keepdim=True).values, cost.max(1, keepdim=True).values
    w = torch.softmax(-(cost - low) / (cfg.temperature * (high - low) + 1e-12), 1)
    return (w[:, :, None, None] * sequences.reshape(-1, cfg.samples, *sequences.shape[1:])).sum(1)


def advance(plan: torch.Tensor, max_speed_mm_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The action to apply now, U[0] through the constraint (B, 9), and the plan shifted by one step."""
    return constrain_action(plan[:, 0], max_speed_mm_s), torch.cat([plan[:, 1:], plan[:, -1:]], 1)


class SurrogateMPCController:
    """MPPI through the learned surrogate: act(obs (B, 24), reference (B, T, 6) or (T, 6), t) -> (B, 9) mm/s.

    Deployable: it sees what a policy sees, o_t and its own a_{t-1}. The state h_t is estimated from the real (o, a)
    pairs as a policy's is (`deployment.StateEstimator`); the K sequences are rolled out through the surrogate
    from (h_t, o_t) with eq. (1) and scored on its predicted poses. `model_steps` counts surrogate steps taken in
    planning (K x H x iterations per robot and control step)."""

    privileged = False

    def __init__(self, surrogate: Surrogate, config: MPPIConfig = MPPIConfig(), warmup_steps: int = 50):
        self.surrogate, self.config = for_evaluation(surrogate), config  # float64, as a policy runs
        self.estimator = StateEstimator(self.surrogate, warmup_steps)
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.plan, self.prev, self.model_steps = None, None, 0
        self.generator = None

    def keep_first(self, n: int) -> None:
        """The batch keeps its first n robots: so do the estimator and the plans."""
        self.estimator.keep_first(n)
        self.plan = None if self.plan is None else self.plan[:n]
        self.prev = None if self.prev is None else tuple(x[:n] for x in self.prev)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, reference: torch.Tensor, t: int) -> torch.Tensor:
        cfg, dtype = self.config, EVAL_DTYPE
        obs = obs.to(dtype)
        batch, k, like = obs.shape[0], cfg.samples, dict(dtype=dtype, device=obs.device)
        if self.generator is None:
            self.generator = torch.Generator(device=obs.device).manual_seed(cfg.seed)
        h_t = self.estimator.state(batch, self.prev)
        if self.plan is None:
            self.plan = torch.zeros(batch, cfg.horizon_steps, 9, **like)
        a_prev = obs.new_zeros(batch, 9) if self.prev is None else self.prev[1]
        target = horizon_targets(reference, t, cfg, batch, **like)
        action, self.plan = plan_through(self.surrogate, self.plan, h_t, obs, a_prev, target, cfg, self.generator)
        self.model_steps += batch * k * cfg.horizon_steps * cfg.iterations
        self.prev = (obs, action)
        return action


@torch.no_grad()
def plan_through(surrogate: Surrogate, plan: torch.Tensor, h_t: torch.Tensor, obs: torch.Tensor, a_prev: torch.Tensor,
                 target: torch.Tensor, cfg: MPPIConfig, generator: torch.Generator) -> tuple:
    """One control step of MPPI through the surrogate from its state h_t (B, L, H), o_t (B, 24) and a_{t-1} (B, 9),
    scored on target (B K, H, 6) (`horizon_targets`): the action to apply (B, 9) mm/s and the plan shifted for the
    next step, from the plan (B, H, 9)."""
    batch, k = obs.shape[0], cfg.samples
    for _ in range(cfg.iterations):
        seqs = sample_sequences(plan, cfg, generator, MAX_MOTOR_SPEED_MM_S)
        h, o = h_t.repeat_interleave(k, 0), obs.repeat_interleave(k, 0)
        last, cost = a_prev.repeat_interleave(k, 0), obs.new_zeros(batch * k)
        for i in range(cfg.horizon_steps):
            h, o = surrogate.step(h, o, seqs[:, i])  # eq. (1)
            cost = cost + step_cost(o, target[:, i], seqs[:, i] - last, cfg.weights, action=seqs[:, i])
            last = seqs[:, i]
        plan = refine(seqs, cost, cfg)
    return advance(plan, MAX_MOTOR_SPEED_MM_S)
