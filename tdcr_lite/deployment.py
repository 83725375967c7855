"""A trained policy deployed on the robot: the surrogate as its state estimator, both in float64.

The surrogate runs beside the robot as the state estimator, updated with the robot's real observations; the policy
acts on (o_t, h_t, a_{t-1}, r_t); the action constraint applies (eq. 5).

Both run as float64 copies of their trained weights (`runtime.for_evaluation`: why, and how far runs then
repeat across CPUs).
"""
from __future__ import annotations

import torch

from .policy import Policy
from .runtime import EVAL_DTYPE, for_evaluation
from .surrogate import Surrogate
from .checkpoint import CheckpointError
from .policy import load_policy


def trained_surrogate(payload: dict) -> dict | None:
    """The surrogate a policy checkpoint's payload records it was trained through: {"config": SurrogateConfig as a
    dict, "sha256": its weights' digest}, or None for a checkpoint saved before the record was kept."""
    record = payload["meta"].get("surrogate")
    return record if isinstance(record, dict) and isinstance(record.get("config"), dict) else None


def check_surrogate(policy_path, payload: dict, surrogate: Surrogate, surrogate_path="the surrogate",
                    expected: dict | None = None) -> None:
    """Refuse (ValueError naming both files) to deploy a policy through a surrogate of another kind or size than
    the one it was trained through: its h_t would be another state than the one the policy learnt to read.
    expected: that surrogate's config as a dict, where the checkpoint does not record it (`trained_surrogate`)."""
    from dataclasses import asdict

    record = trained_surrogate(payload)
    trained = record["config"] if record else expected
    keys = ("kind", "hidden", "layers")
    given = {k: asdict(surrogate.config)[k] for k in keys}
    shown = ", ".join(f"{k} {v}" for k, v in given.items())
    if trained is not None and any(trained.get(k) != given[k] for k in keys):
        want = ", ".join(f"{k} {trained.get(k)}" for k in keys)
        raise ValueError(f"{policy_path}: trained through a surrogate of {want}; {surrogate_path} is one of {shown}: "
                         "deploy it through the surrogate it was trained with")
    state_dim = payload["config"].get("state_dim")
    if payload["config"].get("use_state", True) and state_dim != surrogate.config.hidden:
        raise ValueError(f"{policy_path}: reads a state h_t of {state_dim} numbers; {surrogate_path} ({shown}) gives "
                         f"{surrogate.config.hidden}")


def load_controller(policy_path, surrogate: Surrogate, device="cpu", surrogate_path="the surrogate",
                    expected: dict | None = None) -> "PolicyController":
    """A policy checkpoint deployed with the state-estimator warm-up it was trained with (its N_i), through a
    surrogate of the kind and size it was trained through (`check_surrogate`, with surrogate_path and expected)."""
    policy, payload = load_policy(policy_path, device)
    check_surrogate(policy_path, payload, surrogate, surrogate_path, expected)
    try:
        warmup = payload["meta"]["configs"]["train"]["warmup_steps"]
    except (KeyError, TypeError):
        raise CheckpointError(f"{policy_path}: meta.configs.train.warmup_steps missing; expected the training "
                              "configuration a tdcr_lite policy is saved with") from None
    return PolicyController(policy, surrogate, warmup_steps=warmup)


def reference_window(reference: torch.Tensor, t: int, lookahead: int, batch: int, device="cpu") -> torch.Tensor:
    """r_t: reference (B, T, 6) (one per robot) or (T, 6) (the same for all) at steps t .. t + lookahead - 1, the
    end repeated -> (batch, lookahead, 6) in EVAL_DTYPE."""
    ref = reference if reference.ndim == 3 else reference[None]
    idx = torch.clamp(torch.arange(t, t + lookahead), max=ref.shape[1] - 1)
    return ref[:, idx].to(dtype=EVAL_DTYPE, device=device).expand(batch, len(idx), ref.shape[-1])


class StateEstimator:
    """The surrogate as a state estimator on the robot: h_t from the real (o, a) pairs, re-warmed at every step from
    h = 0 over the last N_i - 1 pairs, exactly the warm-up a policy sees in training (`bptt.warm_start`).

    One filter running from the start of the run instead is cheaper, but over a long run its state drifts outside
    what training covered (on the robot the augmented policy's error on O at 23 mm/s rose from 15 to 54 mm).
    The surrogate is used as given (its dtype): the controllers hand it their float64 copy.
    """

    def __init__(self, surrogate: Surrogate, warmup_steps: int = 50):
        if warmup_steps < 2:
            raise ValueError(f"warmup_steps: expected >= 2 (N_i), got {warmup_steps}")
        self.surrogate, self.warmup_steps = surrogate, warmup_steps
        self.reset()

    def reset(self) -> None:
        self.chains = None  # (n, B, L, H): chain k has filtered the last k + 1 real pairs from h = 0

    def keep_first(self, n: int) -> None:
        """The batch keeps its first n robots."""
        if self.chains is not None:
            self.chains = self.chains[:, :n]

    def state(self, batch: int, prev: tuple | None) -> torch.Tensor:
        """h_t (B, L, H) after the previous pair prev = (o_{t-1} (B, 24), a_{t-1} (B, 9)) (None at the start)."""
        if prev is None:
            return self.surrogate.initial_state(batch)
        # One batched step advances every staggered chain: the same result as re-filtering the window from zero
        # at every step, at the cost of one surrogate call.
        zero = self.surrogate.initial_state(batch)[None]
        chains = zero if self.chains is None else torch.cat([zero, self.chains[: self.warmup_steps - 2]])
        n = chains.shape[0]
        o, a = (x[None].expand(n, *x.shape).reshape(n * batch, -1) for x in prev)
        self.chains = self.surrogate.core(chains.reshape(n * batch, *chains.shape[2:]), o, a).reshape(chains.shape)
        return self.chains[-1]


class PolicyController:
    """The trained policy on the robot, with the surrogate as its state estimator (float64 copies, no gradient).

    act(obs (B, 24), reference (B, T, 6), t): estimates h_t from the robot's real (o, a) pairs (`StateEstimator`),
    then acts on (o_t, h_t, a_{t-1}, r_t) with r_t = reference[:, t .. t + N_r - 1] (the end of the reference
    repeated). Each row of the batch is its own robot (`evaluation.track_many`).
    """

    def __init__(self, policy: Policy, surrogate: Surrogate, warmup_steps: int = 50):
        self.policy, self.surrogate = for_evaluation(policy), for_evaluation(surrogate)
        self.estimator = StateEstimator(self.surrogate, warmup_steps)
        self.warmup_steps = warmup_steps
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.prev = None  # (o_{t-1}, a_{t-1})

    def keep_first(self, n: int) -> None:
        """The batch keeps its first n robots (`evaluation.track_many` drops ended runs): so does the estimator."""
        self.estimator.keep_first(n)
        if self.prev is not None:
            self.prev = tuple(x[:n] for x in self.prev)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, reference: torch.Tensor, t: int) -> torch.Tensor:
        """obs (B, 24), reference (B, T, 6) (one per robot) or (T, 6) (the same for all), t -> action (B, 9) mm/s."""
        obs = obs.to(EVAL_DTYPE)
        batch = obs.shape[0]
        h = self.estimator.state(batch, self.prev)
        a_prev = obs.new_zeros(batch, 9) if self.prev is None else self.prev[1]
        ref = reference_window(reference, t, self.policy.config.lookahead, batch, obs.device)
        if self.policy.config.position_only:
            ref = ref[..., :3]
        a = self.policy.act(obs, h[:, -1], a_prev, ref)
        self.prev = (obs, a)
        return a
