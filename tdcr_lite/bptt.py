"""Backpropagation through time through the frozen surrogate: eq. (7), (9) and (10), made concrete.

Rollout (fig. 1b). From a data window: warm up the surrogate state on N_i real steps (no gradient), then for
i = 1..N_p let the policy act and the surrogate predict:

    a_{t+i-1} = constrain(a_{t+i-2} + pi_mu(o_hat_{t+i-1}, h_{t+i-1}, a_{t+i-2}, r_{t+i-1}))         eq. (5)
    h_{t+i}, o_hat_{t+i} = surrogate(h_{t+i-1}, o_hat_{t+i-1}, a_{t+i-1})                           eq. (1)
    l_{t+i} = w_p |p_hat - p*|^2 + w_R d(R_hat, R*)^2 + alpha |Delta a_{t+i-1}|^2                   eq. (9)
              (+ beta |a_{t+i-1}|^2: not in the paper, 0 by default; see CostWeights.motion)
    J = 1/N_p sum_i lambda^{i-1} l_{t+i}, averaged over the batch                                  eq. (7)

with d(R_hat, R*)^2 = |R_hat - R*|_F^2 / 2 (chordal: = theta^2 for small angles, smooth everywhere). The
surrogate's parameters are frozen (eval mode, requires_grad False) but gradients flow through it.

The analysis tools of notebook 02 (finite differences, the explicit sum over paths of eq. (10), the
score-function estimator) are in `tdcr_lite.course.gradients`.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from . import so3
from .actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from .policy import Policy
from .robot import POSE_SLICE
from .surrogate import Surrogate


@dataclass(frozen=True)
class CostWeights:
    """Weights of eq. (9). Defaults: the authors' 0.001 x MSE(position, mm^2) + 40 x MSE(rotation vector, rad^2)
    + 10 x MSE(Delta a, (mm/s)^2), written as squared norms (a mean over 3, 3 and 9 numbers).

    `motion` (beta) adds beta |a|^2, a penalty on the commanded motor speeds themselves. It is not in the paper
    (0 gives eq. (9) exactly). A position-only reference fixes 3 of the 6 configuration degrees of freedom; with
    nothing holding the other 3, the configuration wanders off along them over a long run. beta makes motion that
    does not help tracking cost something, as the minimum-norm solution of a pseudo-inverse Jacobian does."""

    position: float = 0.001 / 3  # 1/mm^2
    rotation: float = 40.0 / 3  # 1/rad^2
    action: float = 10.0 / 9  # alpha, 1/(mm/s)^2
    discount: float = 1.0  # lambda of eq. (7)
    motion: float = 0.0  # beta, 1/(mm/s)^2: beta |a|^2 (not in the paper)


def step_cost(obs_pred, target, delta_a, w: CostWeights, position_only: bool = False, action=None):
    """l of eq. (9) per sample (and step). obs_pred (..., 24), target (..., 6 or 3), delta_a (..., 9), action a
    (..., 9) mm/s (needed only when w.motion > 0) -> (...)."""
    cost = pose_cost(obs_pred[..., POSE_SLICE], target, w, position_only) + w.action * (delta_a ** 2).sum(-1)
    if w.motion:
        if action is None:
            raise ValueError("step_cost: CostWeights.motion > 0 needs the action a (..., 9)")
        cost = cost + w.motion * (action ** 2).sum(-1)
    return cost


def pose_cost(pose, target, w: CostWeights = CostWeights(), position_only: bool = False):
    """The pose terms of eq. (9): w_p |p - p*|^2 + w_R d(R, R*)^2. pose (..., 6), target (..., 6 or 3) -> (...)."""
    cost = w.position * ((pose[..., :3] - target[..., :3]) ** 2).sum(-1)
    if not position_only:
        chordal = ((so3.exp(pose[..., 3:]) - so3.exp(target[..., 3:])) ** 2).sum((-1, -2))
        cost = cost + w.rotation * 0.5 * chordal
    return cost


@dataclass
class Window:
    """One batch of training windows: N_i real steps, then the references for N_p steps plus N_r look-ahead."""

    obs: torch.Tensor  # (B, N_i, 24) real observations; the last one is o_t
    actions: torch.Tensor  # (B, N_i - 1, 9) real actions; the last one is a_{t-1}
    references: torch.Tensor  # (B, N_p + N_r - 1 or more, 6 | 3): reference[:, k] = T*_{t+1+k}

    def to(self, dtype=None, device=None) -> "Window":
        return Window(*(x.to(dtype=dtype, device=device) for x in (self.obs, self.actions, self.references)))


@dataclass
class Rollout:
    costs: torch.Tensor  # (B, N_p): l_{t+1} .. l_{t+N_p}
    objective: torch.Tensor  # scalar J of eq. (7)
    actions: list  # N_p tensors (B, 9), in the graph
    predictions: torch.Tensor  # (B, N_p, 24)


def warm_start(surrogate: Surrogate, window: Window):
    """h_t from N_i - 1 real steps (no gradient, as in training), with o_t and a_{t-1}."""
    with torch.no_grad():
        h = surrogate.filter(window.obs[:, :-1], window.actions)
    return h, window.obs[:, -1], window.actions[:, -1]


def rollout(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
            weights: CostWeights = CostWeights()) -> Rollout:
    """Policy and frozen surrogate in a loop for n_steps (N_p). See the module docstring for the equations."""
    n_r = policy.config.lookahead
    if window.references.shape[1] < n_steps + n_r - 1:
        raise ValueError(f"references: need {n_steps + n_r - 1} steps for N_p = {n_steps}, N_r = {n_r}, "
                         f"got {window.references.shape[1]}")
    h, obs, a_prev = warm_start(surrogate, window)
    a_start, actions, preds = a_prev, [], []
    for i in range(n_steps):  # the recurrence: only what step i + 1 needs is computed inside the loop
        delta = policy(obs, h[:, -1], a_prev, window.references[:, i:i + n_r])  # eq. (5)
        a = constrain_action(a_prev + delta, MAX_MOTOR_SPEED_MM_S)
        h, obs = surrogate.step(h, obs, a)  # eq. (1)
        actions.append(a)
        preds.append(obs)
        a_prev = a
    costs = rollout_costs(window, preds, actions, a_start, weights, policy.config.position_only)
    return Rollout(costs, objective(costs, weights.discount), actions, torch.stack(preds, 1))


def rollout_costs(window: Window, predictions: list, actions: list, a_start: torch.Tensor, weights: CostWeights,
                  position_only: bool) -> torch.Tensor:
    """l of eq. (9) for all N_p steps of a rollout at once (each l_{t+i} depends only on step i's prediction and
    actions): predictions and actions N_p tensors (B, 24) and (B, 9), a_start a_{t-1} (B, 9) -> (B, N_p)."""
    preds_t, actions_t = torch.stack(predictions, 1), torch.stack(actions, 1)  # (B, N_p, 24), (B, N_p, 9)
    previous = torch.cat([a_start[:, None], actions_t[:, :-1]], 1)  # a_{t+i-2}: Delta a = a - previous
    return step_cost(preds_t, window.references[:, :len(actions)], actions_t - previous, weights, position_only,
                     actions_t)


def objective(costs: torch.Tensor, discount: float) -> torch.Tensor:
    """J of eq. (7) from the step costs (..., B, N_p): 1/N_p sum_i lambda^(i-1) l_{t+i}, averaged over the batch;
    (...) (a scalar for one batch; one J per member for a stack's costs reshaped to (K, B, N_p))."""
    n_steps = costs.shape[-1]
    weights = discount ** torch.arange(n_steps, dtype=costs.dtype, device=costs.device)
    return (costs * weights).sum(-1).mean(-1) / n_steps  # eq. (7)


def frozen(surrogate: Surrogate) -> Surrogate:
    """The surrogate as used in policy optimisation: eval mode (no dropout), no parameter gradients."""
    surrogate.eval()
    surrogate.requires_grad_(False)
    return surrogate


def window_at(dataset, starts, n_warmup: int, n_references: int, dtype=torch.float32, device="cpu") -> Window:
    """Windows starting at rows `starts`: N_i real steps, then the next n_references measured poses as references."""
    import numpy as np

    idx = np.asarray(starts)[:, None] + np.arange(n_warmup + n_references)
    obs = torch.as_tensor(dataset.obs[idx], dtype=dtype, device=device)
    act = torch.as_tensor(dataset.action[idx[:, : n_warmup - 1]], dtype=dtype, device=device)
    return Window(obs[:, :n_warmup], act, obs[:, n_warmup:, POSE_SLICE].clone())


def sample_windows(dataset, sessions, batch: int, n_warmup: int, n_steps: int, lookahead: int, seed: int = 0,
                   dtype=torch.float32, reference_offset_mm=None) -> Window:
    """A batch of data windows at random rows of the sessions: N_i real steps, then the measured future poses as
    references (no augmentation).

    reference_offset_mm: optional (3,) shift of the reference positions, to make a tracking error appear.
    """
    import numpy as np

    from .data import window_starts

    length = n_warmup + n_steps + lookahead
    starts = np.random.default_rng(seed).choice(window_starts(dataset, sessions, length), batch)
    window = window_at(dataset, starts, n_warmup, n_steps + lookahead, dtype)
    if reference_offset_mm is not None:
        window.references[..., :3] += torch.as_tensor(reference_offset_mm, dtype=dtype)
    return window
