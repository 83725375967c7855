"""Reference solution of notebook 02's exercise: J of eq. (7) for one batch of windows, step by step."""
from tdcr_lite import bptt
from tdcr_lite.actions import constrain_action


def rollout_objective(policy, surrogate, window, n_steps, weights):
    h, obs, a_prev = bptt.warm_start(surrogate, window)  # N_i real steps, no gradient
    total = 0.0
    for i in range(n_steps):
        ref = window.references[:, i:i + policy.config.lookahead]  # r_t of eq. (6)
        a = constrain_action(a_prev + policy(obs, h[:, -1], a_prev, ref))  # eq. (5)
        h, obs = surrogate.step(h, obs, a)  # eq. (1)
        total = total + weights.discount ** i * bptt.step_cost(obs, window.references[:, i], a - a_prev, weights)  # eq. (9)
        a_prev = a
    return total.mean() / n_steps  # eq. (7)
