"""Reference solution of notebook 04's first exercise: one step of the policy, eq. (5)."""
from tdcr_lite.actions import constrain_action


def policy_action(policy, obs, h, a_prev, references, i):
    window = references[:, i:i + policy.config.lookahead]  # r_t: the next N_r reference poses
    delta = policy(obs, h[:, -1], a_prev, window)  # Delta a_t = pi(o_t, h_t, a_{t-1}, r_t), h_t of the last layer
    return constrain_action(a_prev + delta)  # a_t = constrain(a_{t-1} + Delta a_t)
