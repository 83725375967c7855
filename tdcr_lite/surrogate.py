"""The dynamics surrogate of eq. (1): a recurrent model of the robot, learned from logged data.

    h_{t+1} = f_theta(h_t, o_t, a_t)                      # eq. (1), the recurrent core
    o_{t+1} = o_t + g_psi(h_{t+1})                        # eq. (1), the residual head

f is a stack of GRU cells with LayerNorm on the update, reset and candidate pre-activations and dropout on the
candidate (the authors' design); layer i takes the output of layer i-1. g is Linear -> LayerNorm -> ELU -> dropout
-> Linear, predicting the normalised change of the observation. Inputs are normalised with statistics of the
training split, stored inside the model (buffers), so a model never depends on the dataset it came from.

The hidden state h is a tensor (B, layers, hidden). `kind="mlp"` replaces the recurrent core by a memoryless
MLP on (o_t, a_t): the same head, the same training, no state (the baseline that shows why memory matters).

Three ways to run it:
- `step(h, o, a)`: one step of eq. (1);
- `filter(obs, actions, h)`: update h from *real* observations beside the robot (the policy's state estimator);
- `rollout(h, o, actions)`: fully auto-regressive prediction, each predicted o fed back.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from . import checkpoint
from .data import Normalization
from .robot import ACTION_DIM, OBS_DIM

FORMAT = "tdcr_lite.surrogate"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class SurrogateConfig:
    """Architecture. The tiny default trains on a laptop CPU in minutes; `paper()` is the authors' size."""

    kind: str = "gru"  # "gru" (eq. 1) or "mlp" (memoryless baseline)
    hidden: int = 128  # GRU cells per layer (or MLP width)
    layers: int = 2  # stacked GRU cells (or MLP hidden layers)
    head_hidden: int = 128  # width of the residual head
    dropout: float = 0.3  # on the GRU candidate and in the head (the authors' value; less overfits the tiny data)

    def __post_init__(self):
        if self.kind not in ("gru", "mlp"):
            raise ValueError(f"SurrogateConfig.kind: expected 'gru' or 'mlp', got {self.kind!r}")
        if min(self.hidden, self.layers, self.head_hidden) < 1 or not 0 <= self.dropout < 1:
            raise ValueError("SurrogateConfig: hidden, layers, head_hidden >= 1 and 0 <= dropout < 1 required")

    @staticmethod
    def paper() -> "SurrogateConfig":
        """3 x 1024 GRU cells, a 1024 head, dropout 0.3: about 17 M parameters (GPU work)."""
        return SurrogateConfig(kind="gru", hidden=1024, layers=3, head_hidden=1024, dropout=0.3)


class LayerNormGRUCell(nn.Module):
    """GRU cell with LayerNorm on each gate's pre-activation and dropout on the candidate.

    r = sigma(LN_r(W_r x + U_r h)), z = sigma(LN_z(W_z x + U_z h)), n = drop(tanh(LN_n(W_n x + r * (U_n h)))),
    h' = (1 - z) * n + z * h.  x (B, input), h (B, hidden) -> h' (B, hidden).
    """

    def __init__(self, input_size: int, hidden: int, dropout: float):
        super().__init__()
        self.x2h = nn.Linear(input_size, 3 * hidden)
        self.h2h = nn.Linear(hidden, 3 * hidden)
        self.ln_r, self.ln_z, self.ln_n = nn.LayerNorm(hidden), nn.LayerNorm(hidden), nn.LayerNorm(hidden)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        xr, xz, xn = self.x2h(x).chunk(3, -1)
        hr, hz, hn = self.h2h(h).chunk(3, -1)
        r = torch.sigmoid(self.ln_r(xr + hr))
        z = torch.sigmoid(self.ln_z(xz + hz))
        n = self.drop(torch.tanh(self.ln_n(xn + r * hn)))
        return (1 - z) * n + z * h


class Surrogate(nn.Module):
    """Eq. (1). Observations (B, 24) in the robot's units, actions (B, 9) mm/s, state (B, layers, hidden)."""

    def __init__(self, config: SurrogateConfig, normalization: Normalization):
        super().__init__()
        self.config = config
        for name in ("obs_mean", "obs_std", "action_mean", "action_std", "delta_std"):
            self.register_buffer(name, torch.as_tensor(getattr(normalization, name), dtype=torch.float32))
        self.normalization_sessions = list(normalization.sessions)
        n_in = OBS_DIM + ACTION_DIM
        if config.kind == "gru":
            sizes = [n_in] + [config.hidden] * config.layers
            self.cells = nn.ModuleList(LayerNormGRUCell(sizes[i], config.hidden, config.dropout) for i in range(config.layers))
        else:
            layers, width = [], n_in
            for _ in range(config.layers):
                layers += [nn.Linear(width, config.hidden), nn.LayerNorm(config.hidden), nn.ELU()]
                width = config.hidden
            self.body = nn.Sequential(*layers)
        self.head = nn.Sequential(
            nn.Linear(config.hidden, config.head_hidden), nn.LayerNorm(config.head_hidden), nn.ELU(),
            nn.Dropout(config.dropout), nn.Linear(config.head_hidden, OBS_DIM),
        )

    @property
    def state_layers(self) -> int:
        return self.config.layers if self.config.kind == "gru" else 1

    def initial_state(self, batch: int) -> torch.Tensor:
        """h_0 = 0, (B, layers, hidden)."""
        return self.obs_mean.new_zeros(batch, self.state_layers, self.config.hidden)

    def core(self, h: torch.Tensor, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """f_theta: h_{t+1} from h_t (B, L, H), o_t (B, 24), a_t (B, 9)."""  # eq. (1)
        x = torch.cat([(obs - self.obs_mean) / self.obs_std, (action - self.action_mean) / self.action_std], -1)
        if self.config.kind == "mlp":
            return self.body(x)[:, None, :]
        states = []
        for i, cell in enumerate(self.cells):
            x = cell(x, h[:, i])
            states.append(x)
        return torch.stack(states, 1)

    def predict_obs(self, h_next: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """o_{t+1} = o_t + delta_std * g_psi(h_{t+1}): the residual head on the top layer."""  # eq. (1)
        return obs + self.delta_std * self.head(h_next[:, -1])

    def step(self, h: torch.Tensor, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step of eq. (1): (h_{t+1}, o_{t+1} predicted)."""
        h_next = self.core(h, obs, action)
        return h_next, self.predict_obs(h_next, obs)

    def filter(self, obs: torch.Tensor, actions: torch.Tensor, h: torch.Tensor | None = None) -> torch.Tensor:
        """Run beside the robot: update h from real observations. obs (B, T, 24), actions (B, T, 9) -> h_T."""
        h = self.initial_state(obs.shape[0]) if h is None else h
        for t in range(obs.shape[1]):
            h = self.core(h, obs[:, t], actions[:, t])
        return h

    def rollout(self, h: torch.Tensor, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Auto-regressive prediction from the real o_t (B, 24) under actions (B, H, 9).

        Returns the predicted observations (B, H, 24) (entry k follows actions[:, k]) and the final state.
        """
        preds = []
        for k in range(actions.shape[1]):
            h, obs = self.step(h, obs, actions[:, k])
            preds.append(obs)
        return torch.stack(preds, 1), h

    def predict(self, obs_hist: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The common predictor interface (see `prediction`): filter over the history, then roll out.

        obs_hist (B, W, 24) real observations o_s..o_{s+W-1}; actions (B, W - 1 + H, 9) a_s..a_{s+W+H-2}.
        Returns predictions of o_{s+W}..o_{s+W+H-1}, (B, H, 24).
        """
        w = obs_hist.shape[1]
        h = self.filter(obs_hist[:, : w - 1], actions[:, : w - 1])
        return self.rollout(h, obs_hist[:, -1], actions[:, w - 1:])[0]


def save(path, model: Surrogate, train_state: dict | None = None, meta: dict | None = None):
    """Atomic checkpoint: weights (with normalisation buffers), config, normalisation, optional training state."""
    norm = {k: getattr(model, k).tolist() for k in ("obs_mean", "obs_std", "action_mean", "action_std", "delta_std")}
    norm["sessions"] = model.normalization_sessions
    return checkpoint.save(path, {
        "format": FORMAT, "format_version": FORMAT_VERSION, "config": asdict(model.config),
        "normalization": norm, "state_dict": model.state_dict(), "train_state": train_state, "meta": meta or {},
    })


def load(path, device="cpu", expected_config: SurrogateConfig | None = None) -> tuple[Surrogate, dict]:
    """Load a surrogate checkpoint (eval mode). Raises checkpoint.CheckpointError naming the file on any mismatch."""
    payload = checkpoint.load(path, FORMAT, FORMAT_VERSION)
    try:
        config = SurrogateConfig(**payload["config"])
    except (TypeError, ValueError) as exc:
        raise checkpoint.CheckpointError(f"{path}: invalid surrogate config {payload['config']}: {exc}") from exc
    if expected_config is not None and config != expected_config:
        raise checkpoint.CheckpointError(f"{path}: holds config {config}, expected {expected_config}")
    n = payload.get("normalization")
    fields = ("obs_mean", "obs_std", "action_mean", "action_std", "delta_std", "sessions")
    if not isinstance(n, dict) or any(k not in n for k in fields):
        raise checkpoint.CheckpointError(f"{path}: 'normalization' must be a dict with {', '.join(fields)}")
    norm = Normalization(obs_mean=n["obs_mean"], obs_std=n["obs_std"], action_mean=n["action_mean"],
                         action_std=n["action_std"], delta_mean=[0.0] * OBS_DIM, delta_std=n["delta_std"],
                         sessions=n["sessions"])
    model = Surrogate(config, norm)
    checkpoint.fit_weights(path, model, payload["state_dict"], config)
    return model.to(device).eval(), payload
