"""Reference solution of notebook 04's exercise: one training iteration of the policy through the frozen surrogate."""
import torch

from tdcr_lite import bptt


def training_step(policy, surrogate, window, n_steps, weights, optimiser, grad_clip):
    bptt.frozen(surrogate)  # eq. (10) differentiates through the surrogate; only the policy's weights mu move
    optimiser.zero_grad()  # the gradient of this batch alone
    objective = bptt.rollout(policy, surrogate, window, n_steps, weights).objective  # J of eq. (7)
    objective.backward()  # eq. (10): backpropagation through time
    torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
    optimiser.step()
    return objective.item()
