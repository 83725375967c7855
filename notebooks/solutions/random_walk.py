"""Reference solution of notebook 03's second exercise: the masked random walk of eq. (13) from its draws."""
import torch


def random_walk(uniform, p_step, step_scale, walk_before):
    jumps = uniform[:, 0] < p_step  # m_k ~ Bernoulli(p_step): (k, B, 5)
    sizes = (2 * uniform[:, 1] - 1) * step_scale  # w_k ~ U(-A, A), mm or rad per dimension
    moves = jumps * sizes  # m_k w_k: zero where no jump
    walk = walk_before[None] + torch.cumsum(moves, 0)  # the sum over k <= i, from where the walk stood
    return walk.transpose(0, 1)  # (B, k, 5): sample, frame, dimension
