"""The tracking policy of eq. (5): Delta a_t = pi_mu(o_t, h_t, a_{t-1}, r_t), a_t = constrain(a_{t-1} + Delta a_t).

r_t = (T*_{t+1}, ..., T*_{t+N_r}) is the look-ahead window of the reference (eq. 6), poses of 6 numbers (position
mm, rotation vector rad), or 3 numbers for the position-only variant. h_t is the surrogate's top-layer state
(the surrogate runs beside the robot as the state estimator); the `use_state=False` variant ignores it.

The network is an MLP (LayerNorm, ELU, dropout), the authors' code default; `PolicyConfig.paper()` is their size
(4 x 1024, dropout 0.3). Inputs are normalised with the dataset statistics stored in the model: observations and
actions as in the surrogate; the reference window by `reference_encoding`:

- "absolute" (the paper: "all inputs are standardized ... based on the dataset statistics"): (T* - mean) / std
  with the pose's statistics;
- "relative": (T* - T_t) / std, the window seen from the current measured pose. It hands the policy its tracking
  error directly, which is what reference augmentation sets out to teach; a checkpoint without the field was
  trained with it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

import torch
from torch import nn

from . import checkpoint
from .actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from .data import Normalization
from .robot import ACTION_DIM, OBS_DIM, POSE_SLICE

ENCODINGS = ("absolute", "relative")
FORMAT = "tdcr_lite.policy"  # the checkpoint kind (`checkpoint.load` refuses any other)
FORMAT_VERSION = 1


@dataclass(frozen=True)
class PolicyConfig:
    hidden: int = 128  # width of each hidden layer
    layers: int = 2  # hidden layers
    dropout: float = 0.0  # after each hidden layer (the authors: 0.3)
    lookahead: int = 50  # N_r, reference steps the policy sees
    use_state: bool = True  # condition on the surrogate state h_t (the paper's policy)
    position_only: bool = False  # 3-D references (position only)
    state_dim: int = 128  # size of h_t (the surrogate's hidden width)
    reference_encoding: str = "absolute"  # the paper's standardised references, or "relative" to the current pose

    def __post_init__(self):
        if min(self.hidden, self.layers, self.lookahead, self.state_dim) < 1 or not 0 <= self.dropout < 1:
            raise ValueError("PolicyConfig: hidden, layers, lookahead, state_dim >= 1 and 0 <= dropout < 1 required")
        if self.reference_encoding not in ENCODINGS:
            raise ValueError(f"PolicyConfig.reference_encoding: expected one of {ENCODINGS}, got "
                             f"{self.reference_encoding!r}")

    @property
    def reference_dim(self) -> int:
        return 3 if self.position_only else 6

    @staticmethod
    def paper(state_dim: int = 1024, **overrides) -> "PolicyConfig":
        return PolicyConfig(**{"hidden": 1024, "layers": 4, "dropout": 0.3, "state_dim": state_dim, **overrides})


class Policy(nn.Module):
    """pi_mu of eq. (5). forward(obs (B, 24), h (B, state_dim), a_prev (B, 9), ref (B, N_r, 3|6)) -> Delta a (B, 9)."""

    def __init__(self, config: PolicyConfig, normalization: Normalization):
        super().__init__()
        self.config = config
        for name in ("obs_mean", "obs_std", "action_std"):
            self.register_buffer(name, torch.as_tensor(getattr(normalization, name), dtype=torch.float32))
        n_in = OBS_DIM + ACTION_DIM + config.lookahead * config.reference_dim + (config.state_dim if config.use_state else 0)
        layers, width = [], n_in
        for _ in range(config.layers):
            layers += [nn.Linear(width, config.hidden), nn.LayerNorm(config.hidden), nn.ELU(), nn.Dropout(config.dropout)]
            width = config.hidden
        layers.append(nn.Linear(width, ACTION_DIM))
        self.net = nn.Sequential(*layers)

    def forward(self, obs, h, a_prev, ref):
        return self.action_std * self.net(self.inputs(obs, h, a_prev, ref))

    def inputs(self, obs, h, a_prev, ref):
        """The network's input (B, n_in): o_t, a_{t-1} and r_t standardised (r_t by `reference_encoding`), then h_t."""
        k = self.config.reference_dim
        scale = self.obs_std[POSE_SLICE][:k]
        if self.config.reference_encoding == "absolute":
            centre = self.obs_mean[POSE_SLICE][:k].expand(obs.shape[0], k)
        else:
            centre = obs[:, POSE_SLICE][:, :k]  # where the reference goes, seen from here
        encoded = ((ref - centre[:, None, :]) / scale).flatten(1)
        parts = [(obs - self.obs_mean) / self.obs_std, a_prev / self.action_std, encoded]
        if self.config.use_state:
            parts.append(h)
        return torch.cat(parts, -1)

    def act(self, obs, h, a_prev, ref, max_speed_mm_s: float = MAX_MOTOR_SPEED_MM_S):
        """a_t = constrain(a_{t-1} + pi(o_t, h_t, a_{t-1}, r_t)): the command sent to the robot (B, 9) mm/s."""  # eq. (5)
        return constrain_action(a_prev + self(obs, h, a_prev, ref), max_speed_mm_s)


# ------------------------------------------------------------------ the checkpoint format
def save_policy(path, policy: Policy, train_state=None, meta=None):
    """Write a policy checkpoint atomically (`checkpoint.save`): its config, weights (the normalisation in their
    buffers), an optional resumable training state and metadata."""
    return checkpoint.save(path, {"format": FORMAT, "format_version": FORMAT_VERSION, "config": asdict(policy.config),
                                  "normalization": {}, "state_dict": policy.state_dict(), "train_state": train_state,
                                  "meta": meta or {}})


def load_policy(path, device="cpu") -> tuple[Policy, dict]:
    """Load a policy checkpoint (eval mode); its normalisation is in its weights (buffers)."""
    payload = checkpoint.load(path, FORMAT, FORMAT_VERSION)
    sd = payload["state_dict"]
    if not all(k in sd for k in ("obs_mean", "obs_std", "action_std")):
        raise checkpoint.CheckpointError(f"{path}: no normalisation buffers in the weights")
    zeros24, zeros9 = [0.0] * 24, [0.0] * 9
    norm = Normalization(sd["obs_mean"].numpy(), sd["obs_std"].numpy(), zeros9, sd["action_std"].numpy(),
                              zeros24, zeros24, [])
    fields = payload["config"]
    known = {f.name for f in dataclasses.fields(PolicyConfig)}
    unknown, missing = sorted(set(fields) - known), sorted(known - set(fields))
    if unknown or missing:  # every setting stated: a default never stands in for what the policy was trained with
        raise checkpoint.CheckpointError(f"{path}: config has unknown field(s) {unknown} and lacks {missing}; not a "
                                         "policy of this tdcr_lite")
    try:
        policy_config = PolicyConfig(**fields)
    except (TypeError, ValueError) as exc:
        raise checkpoint.CheckpointError(f"{path}: config {payload['config']} is not a valid PolicyConfig: {exc}") from None
    policy = Policy(policy_config, norm)
    checkpoint.fit_weights(path, policy, payload["state_dict"], payload["config"])
    return policy.to(device).eval(), payload
