"""The gradient of eq. (10) examined three ways, for notebook 02: autograd against finite differences, the explicit
sum over paths from per-step Jacobians, and a score-function (REINFORCE) estimate against the pathwise one.

Eq. (10) as a sum over paths. With the full recurrent state x_i = (h_{t+i}, o_hat_{t+i}, a_{t+i-1}, Delta a_{t+i-1})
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

import torch
from torch.func import functional_call, jacrev

from ..actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from ..bptt import CostWeights, Window, objective, rollout, rollout_costs, step_cost, warm_start
from ..policy import Policy
from ..surrogate import Surrogate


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


def step_jacobians(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                   weights: CostWeights = CostWeights(), sample: int = 0) -> dict:
    """The pieces of eq. (10) for one window (sample) of the batch, with the full state x_i = (h_{t+i}, o_hat_{t+i},
    a_{t+i-1}, Delta a_{t+i-1}) of S numbers and one step x_i = F(x_{i-1}, mu) (torch.func). Small sizes only.

    Returns lists over the steps i = 1..N_p (index i - 1): 'dl' dl_i/dx_i (S,), 'jac_x' dF_i/dx_{i-1} (S, S),
    'jac_mu' dF_i/dmu (S, P), the parameters mu flattened as `flat_parameters` orders them."""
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

    h0, o0, a0 = warm_start(surrogate, window)
    b = sample
    x = torch.cat([h0[b].flatten(), o0[b], a0[b], torch.zeros_like(a0[b])])
    out = {"dl": [], "jac_x": [], "jac_mu": []}
    for i in range(n_steps):
        ref = window.references[b, i:i + n_r]
        jx, jt = jacrev(step, argnums=(0, 1))(x, theta, ref)
        x = step(x, theta, ref).detach()
        out["jac_x"].append(jx)
        out["jac_mu"].append(jt)
        out["dl"].append(jacrev(cost)(x, window.references[b, i]))
    return out


def explicit_gradient(policy: Policy, surrogate: Surrogate, window: Window, n_steps: int,
                      weights: CostWeights = CostWeights()) -> dict:
    """Eq. (10) as an explicit sum over paths, from per-step Jacobians (`step_jacobians`). Small sizes only.

    Returns {'gradient' (P,), 'by_lag' (N_p, P): the part of the gradient from errors `lag` steps after the
    action, 'terms' (N_p, N_p) norms of each (i, j) path term}. Sum of by_lag = gradient.
    """
    theta = flat_parameters(policy)
    batch = window.obs.shape[0]
    total = torch.zeros(n_steps, theta.numel(), dtype=theta.dtype, device=theta.device)  # by lag
    terms = torch.zeros(n_steps, n_steps, dtype=theta.dtype)
    for b in range(batch):
        pieces = step_jacobians(policy, surrogate, window, n_steps, weights, sample=b)
        dl, jac_x, jac_theta = pieces["dl"], pieces["jac_x"], pieces["jac_mu"]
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


def gaussian_rollout(policy, surrogate, window, n_steps, noise_std, generator, weights=CostWeights(),
                     score_function: bool = False) -> tuple:
    """`bptt.rollout` with a Gaussian policy, Delta a ~ N(pi(s), noise_std^2) (mm/s), the noise drawn from
    generator. score_function=True makes the rollout a black box (states and samples detached) and returns the
    summed log pi(Delta a | s) (B,), which carries the gradient, as REINFORCE needs. Returns (costs (B, N_p),
    log_prob or None)."""
    n_r = policy.config.lookahead
    h, obs, a_prev = warm_start(surrogate, window)
    a_start, actions, preds, log_prob = a_prev, [], [], 0.0
    for i in range(n_steps):
        if score_function:
            h, obs, a_prev = h.detach(), obs.detach(), a_prev.detach()
        mean = policy(obs, h[:, -1], a_prev, window.references[:, i:i + n_r])
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        delta = (mean.detach() if score_function else mean) + noise_std * eps
        if score_function:
            log_prob = log_prob - ((delta - mean) ** 2).sum(-1) / (2 * noise_std**2)
        a_prev = constrain_action(a_prev + delta, MAX_MOTOR_SPEED_MM_S)
        h, obs = surrogate.step(h, obs, a_prev)
        actions.append(a_prev)
        preds.append(obs)
    costs = rollout_costs(window, preds, actions, a_start, weights, policy.config.position_only)
    return costs, (log_prob if score_function else None)


def pathwise_gradient(policy, surrogate, window, n_steps, noise_std, generator, weights=CostWeights()):
    """Analytic (reparameterised) gradient of E[J] for the Gaussian policy, from the rollouts of one batch."""
    params = [p for p in policy.parameters() if p.requires_grad]
    costs, _ = gaussian_rollout(policy, surrogate, window, n_steps, noise_std, generator, weights)
    return torch.cat([g.flatten() for g in torch.autograd.grad(objective(costs, weights.discount), params)])


def score_function_gradient(policy, surrogate, window, n_steps, noise_std, generator, weights=CostWeights()):
    """REINFORCE estimate of grad E[J] for the Gaussian policy from the rollouts of one batch, with a
    leave-one-out mean baseline: 1/B sum_b (J_b - mean_{b' != b} J_b') grad log pi(tau_b)."""
    params = [p for p in policy.parameters() if p.requires_grad]
    costs, log_prob = gaussian_rollout(policy, surrogate, window, n_steps, noise_std, generator, weights,
                                       score_function=True)
    discount = weights.discount ** torch.arange(n_steps, dtype=costs.dtype, device=costs.device)
    returns = ((costs * discount).sum(1) / n_steps).detach()
    b = returns.shape[0]
    baseline = (returns.sum() - returns) / max(b - 1, 1)
    surrogate_loss = ((returns - baseline) * log_prob).mean()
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
