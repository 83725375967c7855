"""Reference solution of notebook 02's third exercise: eq. (10) as a sum over paths, for a two-step rollout."""


def two_step_gradient(dl, jac_x, jac_mu, discount):
    n_steps = 2
    first = dl[0] @ jac_mu[0]  # the first action's effect on the first error
    second = dl[1] @ jac_mu[1]  # the second action's effect on the second error
    through = dl[1] @ jac_x[1] @ jac_mu[0]  # the first action's effect on the second error, through x_1 (lag 1)
    return (first + discount * (second + through)) / n_steps  # lambda^(i-1), then the 1/N_p of eq. (10)
