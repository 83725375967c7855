"""Backpropagation through time through the frozen surrogate: eq. (7), (9) and (11), made concrete.

Rollout (fig. 1b). From a data window: warm up the surrogate state on N_i real steps (no gradient), then for
i = 1..N_p let the policy act and the surrogate predict:

    a_{t+i-1} = constrain(a_{t+i-2} + pi_mu(o_hat_{t+i-1}, h_{t+i-1}, a_{t+i-2}, r_{t+i-1}))         eq. (5)
    h_{t+i}, o_hat_{t+i} = surrogate(h_{t+i-1}, o_hat_{t+i-1}, a_{t+i-1})                           eq. (1)
    l_{t+i} = w_p |p_hat - p*|^2 + w_R d(R_hat, R*)^2 + alpha |Delta a_{t+i-1}|^2                   eq. (9)
              (+ beta |a_{t+i-1}|^2: not in the paper, 0 by default; see CostWeights.motion)
    J = 1/N_p sum_i lambda^{i-1} l_{t+i}, averaged over the batch                                  eq. (7)

with d(R_hat, R*)^2 = |R_hat - R*|_F^2 / 2 (chordal: = theta^2 for small angles, smooth everywhere). The
surrogate's parameters are frozen (eval mode, requires_grad False) but gradients flow through it.

Eq. (11) as a sum over paths. With the full recurrent state x_i = (h_{t+i}, o_hat_{t+i}, a_{t+i-1}, Delta a_{t+i-1})
and one step x_i = F(x_{i-1}, mu), l_i = l(x_i):

    grad_mu J = 1/N_p sum_i lambda^{i-1} sum_{j<=i} dl_i/dx_i [prod_{k=j+1..i} dF_k/dx_{k-1}] dF_j/dmu

Each (i, j) term is the path by which the action taken at step j reaches the error at step i; lag = i - j. The
paper writes it with o_hat as the only state; `explicit_gradient` evaluates it with the full state from per-step
Jacobians (torch.func), for small sizes, and splits it by lag.

For comparison, `score_function_gradient` is the REINFORCE estimate of the same gradient for a Gaussian policy
(Delta a ~ N(pi(s), sigma^2)), which treats the rollout as a black box; `pathwise_gradient` is the analytic one
for that same stochastic policy (reparameterised noise).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.func import functional_call, jacrev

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
    pose = obs_pred[..., POSE_SLICE]
    cost = w.position * ((pose[..., :3] - target[..., :3]) ** 2).sum(-1) + w.action * (delta_a ** 2).sum(-1)
    if w.motion:
        if action is None:
            raise ValueError("step_cost: CostWeights.motion > 0 needs the action a (..., 9)")
        cost = cost + w.motion * (action ** 2).sum(-1)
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
    log_prob: torch.Tensor | None  # (B,) sum of log pi(Delta a | s) when sampling


def warm_start(surrogate: Surrogate, window: Window):
    """h_t from N_i - 1 real steps (no gradient, as in training), with o_t and a_{t-1}."""
    with torch.no_grad():
        h = surrogate.filter(window.obs[:, :-1], window.actions)
    return h, window.obs[:, -1], window.actions[:, -1]


def rollout(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int, weights: CostWeights = CostWeights(),
            noise_std: float = 0.0, generator: torch.Generator | None = None, score_function: bool = False) -> Rollout:
    """Policy and frozen surrogate in a loop for n_steps (N_p). See the module docstring for the equations.

    noise_std > 0 samples Delta a ~ N(pi(s), noise_std^2) (mm/s). With score_function=True the rollout is a black
    box (states and samples detached) and `log_prob` carries the gradient, as REINFORCE needs.
    """
    n_r = policy.config.lookahead
    if window.references.shape[1] < n_steps + n_r - 1:
        raise ValueError(f"references: need {n_steps + n_r - 1} steps for N_p = {n_steps}, N_r = {n_r}, "
                         f"got {window.references.shape[1]}")
    h, obs, a_prev = warm_start(surrogate, window)
    actions, preds, log_prob = [], [], 0.0
    a_start = a_prev
    for i in range(n_steps):  # the recurrence: only what step i + 1 needs is computed inside the loop
        ref = window.references[:, i:i + n_r]
        state = (obs.detach(), h.detach(), a_prev.detach()) if score_function else (obs, h, a_prev)
        mean = policy(state[0], state[1][:, -1], state[2], ref)  # eq. (5)
        if noise_std > 0:
            eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
            delta = (mean.detach() if score_function else mean) + noise_std * eps
            if score_function:
                log_prob = log_prob - ((delta - mean) ** 2).sum(-1) / (2 * noise_std**2)
        else:
            delta = mean
        a = constrain_action(state[2] + delta, MAX_MOTOR_SPEED_MM_S)
        h, obs = surrogate.step(state[1], state[0], a)  # eq. (1)
        actions.append(a)
        preds.append(obs)
        a_prev = a
    # eq. (9) for all N_p steps at once (each l_{t+i} depends only on step i's prediction and actions)
    preds_t, actions_t = torch.stack(preds, 1), torch.stack(actions, 1)  # (B, N_p, 24), (B, N_p, 9)
    previous = torch.cat([a_start[:, None], actions_t[:, :-1]], 1)  # a_{t+i-2}: Delta a = a - previous
    costs = step_cost(preds_t, window.references[:, :n_steps], actions_t - previous, weights,
                      policy.config.position_only, actions_t)
    discount = weights.discount ** torch.arange(n_steps, dtype=costs.dtype, device=costs.device)
    objective = (costs * discount).sum(1).mean() / n_steps  # eq. (7)
    return Rollout(costs, objective, actions, preds_t, log_prob if score_function else None)


def frozen(surrogate: Surrogate) -> Surrogate:
    """The surrogate as used in policy optimisation: eval mode (no dropout), no parameter gradients."""
    surrogate.eval()
    surrogate.requires_grad_(False)
    return surrogate


def policy_gradient(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                    weights: CostWeights = CostWeights()) -> torch.Tensor:
    """grad_mu J by autograd, flattened (P,)."""
    params = [p for p in policy.parameters() if p.requires_grad]
    grads = torch.autograd.grad(rollout(policy, surrogate, window, n_steps, weights).objective, params)
    return torch.cat([g.flatten() for g in grads])


def objective_at(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int, flat_params: torch.Tensor,
                 weights: CostWeights = CostWeights()) -> torch.Tensor:
    """J with the policy's parameters replaced by flat_params (for finite differences)."""
    names = [n for n, p in policy.named_parameters() if p.requires_grad]
    shapes = [p.shape for _, p in policy.named_parameters() if p.requires_grad]
    params = dict(zip(names, torch.split(flat_params, [s.numel() for s in shapes])))
    params = {n: v.view(s) for (n, v), s in zip(params.items(), shapes)}
    original = {n: p.detach().clone() for n, p in policy.named_parameters()}
    with torch.no_grad():
        for n, p in policy.named_parameters():
            if n in params:
                p.copy_(params[n])
    try:
        with torch.no_grad():
            return rollout(policy, surrogate, window, n_steps, weights).objective
    finally:
        with torch.no_grad():
            for n, p in policy.named_parameters():
                p.copy_(original[n])


def finite_difference_errors(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                             directions: int = 5, eps: float = 1e-5, seed: int = 0,
                             weights: CostWeights = CostWeights()) -> list:
    """Relative error of the autograd gradient against central differences of J along random unit directions v:
    |(J(mu + eps v) - J(mu - eps v)) / (2 eps) - grad . v| / |grad . v|, one value per direction (use float64)."""
    grad = policy_gradient(policy, surrogate, window, n_steps, weights)
    theta = flat_parameters(policy)
    gen = torch.Generator().manual_seed(seed)
    errors = []
    for _ in range(directions):
        v = torch.randn(theta.shape, dtype=theta.dtype, generator=gen)
        v /= v.norm()
        fd = (objective_at(policy, surrogate, window, n_steps, theta + eps * v, weights)
              - objective_at(policy, surrogate, window, n_steps, theta - eps * v, weights)) / (2 * eps)
        errors.append((abs(fd - grad @ v) / abs(grad @ v)).item())
    return errors


def flat_parameters(policy: Policy) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in policy.parameters() if p.requires_grad])


def explicit_gradient(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                      weights: CostWeights = CostWeights()) -> dict:
    """Eq. (11) as an explicit sum over paths, from per-step Jacobians (torch.func). Small sizes only.

    Returns {'gradient' (P,), 'by_lag' (N_p, P): the part of the gradient from errors `lag` steps after the
    action, 'terms' (N_p, N_p) norms of each (i, j) path term}. Sum of by_lag = gradient.
    """
    names = [n for n, p in policy.named_parameters() if p.requires_grad]
    shapes = [p.shape for _, p in policy.named_parameters() if p.requires_grad]
    theta = flat_parameters(policy)
    n_h = surrogate.state_layers * surrogate.config.hidden
    n_r = policy.config.lookahead

    def unflat(flat):
        parts = torch.split(flat, [s.numel() for s in shapes])
        return {n: v.view(s) for n, v, s in zip(names, parts, shapes)}

    def split_state(x):
        h = x[:n_h].view(1, surrogate.state_layers, surrogate.config.hidden)
        return h, x[n_h:n_h + 24][None], x[n_h + 24:n_h + 33][None]

    def step(x, flat, ref):  # F: x_{i-1} -> x_i, one sample
        h, obs, a_prev = split_state(x)
        delta = functional_call(policy, unflat(flat), (obs, h[:, -1], a_prev, ref[None]))
        a = constrain_action(a_prev + delta, MAX_MOTOR_SPEED_MM_S)
        h2, obs2 = surrogate.step(h, obs, a)
        return torch.cat([h2.flatten(), obs2[0], a[0], (a - a_prev)[0]])

    def cost(x, target):  # l(x_i)
        obs, a, da = x[n_h:n_h + 24][None], x[n_h + 24:n_h + 33][None], x[n_h + 33:][None]
        return step_cost(obs, target[None], da, weights, policy.config.position_only, a)[0]

    batch = window.obs.shape[0]
    total = torch.zeros(n_steps, theta.numel(), dtype=theta.dtype, device=theta.device)  # by lag
    terms = torch.zeros(n_steps, n_steps, dtype=theta.dtype)
    h0, o0, a0 = warm_start(surrogate, window)
    for b in range(batch):
        x = torch.cat([h0[b].flatten(), o0[b], a0[b], torch.zeros_like(a0[b])])
        jac_x, jac_theta, dl = [], [], []
        for i in range(n_steps):
            ref = window.references[b, i:i + n_r]
            jx, jt = jacrev(step, argnums=(0, 1))(x, theta, ref)
            x = step(x, theta, ref).detach()
            jac_x.append(jx)
            jac_theta.append(jt)
            dl.append(jacrev(cost)(x, window.references[b, i]))
        for i in range(n_steps):
            u = dl[i] * weights.discount ** i / n_steps  # dl_i/dx_i, discounted and averaged
            for j in range(i, -1, -1):  # walk the path back from the error at i to the action at j
                contribution = u @ jac_theta[j]
                total[i - j] += contribution / batch
                terms[i, j] += contribution.norm().cpu() / batch
                u = u @ jac_x[j]
    return {"gradient": total.sum(0), "by_lag": total, "terms": terms}


def action_lag_profile(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                       weights: CostWeights = CostWeights()) -> torch.Tensor:
    """Mean |dl_i / da_j| over all (i, j) with i - j = lag: how strongly an error `lag` steps after an action
    depends on it. Autograd, one backward pass per step; (N_p,), lag 0 first."""
    r = rollout(policy, surrogate, window, n_steps, weights)
    sums = torch.zeros(n_steps, dtype=torch.float64)
    counts = torch.zeros(n_steps, dtype=torch.float64)
    for i in range(n_steps):
        grads = torch.autograd.grad(r.costs[:, i].sum(), r.actions[: i + 1], retain_graph=True, allow_unused=True)
        for j, g in enumerate(grads):
            if g is not None:
                sums[i - j] += g.norm(dim=-1).mean().double().cpu()
            counts[i - j] += 1
    return sums / counts


def pathwise_gradient(policy, surrogate, window, n_steps, noise_std, generator, weights=CostWeights()):
    """Analytic (reparameterised) gradient of E[J] for the Gaussian policy, from the rollouts of one batch."""
    params = [p for p in policy.parameters() if p.requires_grad]
    r = rollout(policy, surrogate, window, n_steps, weights, noise_std=noise_std, generator=generator)
    return torch.cat([g.flatten() for g in torch.autograd.grad(r.objective, params)])


def score_function_gradient(policy, surrogate, window, n_steps, noise_std, generator, weights=CostWeights()):
    """REINFORCE estimate of grad E[J] for the Gaussian policy from the rollouts of one batch, with a
    leave-one-out mean baseline: 1/B sum_b (J_b - mean_{b' != b} J_b') grad log pi(tau_b)."""
    params = [p for p in policy.parameters() if p.requires_grad]
    r = rollout(policy, surrogate, window, n_steps, weights, noise_std=noise_std, generator=generator,
                score_function=True)
    discount = weights.discount ** torch.arange(n_steps, dtype=r.costs.dtype, device=r.costs.device)
    returns = ((r.costs * discount).sum(1) / n_steps).detach()
    b = returns.shape[0]
    baseline = (returns.sum() - returns) / max(b - 1, 1)
    surrogate_loss = ((returns - baseline) * r.log_prob).mean()
    return torch.cat([g.flatten() for g in torch.autograd.grad(surrogate_loss, params)])


def compare_estimators(policy, surrogate, windows: list, n_steps: int, noise_std: float, seed: int = 0,
                       weights: CostWeights = CostWeights()) -> dict:
    """Variance of the analytic (pathwise) and the score-function gradient at equal sample budget.

    windows: K batches of B windows each; each batch gives one estimate of each kind from its B rollouts (the
    same windows for both). Variance = sum over parameters of the variance across the K estimates.
    """
    pathwise, score = [], []
    for k, window in enumerate(windows):
        g = torch.Generator(device=window.obs.device).manual_seed(seed + k)
        pathwise.append(pathwise_gradient(policy, surrogate, window, n_steps, noise_std, g, weights))
        g = torch.Generator(device=window.obs.device).manual_seed(seed + k)
        score.append(score_function_gradient(policy, surrogate, window, n_steps, noise_std, g, weights))
    pathwise, score = torch.stack(pathwise), torch.stack(score)
    var_p, var_s = pathwise.var(0).sum().item(), score.var(0).sum().item()
    return {"variance_pathwise": var_p, "variance_score_function": var_s, "ratio": var_s / var_p,
            "mean_pathwise": pathwise.mean(0), "mean_score_function": score.mean(0),
            "budget_rollouts": windows[0].obs.shape[0], "estimates": len(windows)}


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
