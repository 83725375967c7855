"""Reference solution of notebook 01's exercise: one step of eq. (1)."""


def surrogate_step(surrogate, h, obs, action):
    h_next = surrogate.core(h, obs, action)  # f_theta: the recurrent core on normalised (o_t, a_t)
    o_next = obs + surrogate.delta_std * surrogate.head(h_next[:, -1])  # o_t + g_psi(h_{t+1}), denormalised
    return h_next, o_next
