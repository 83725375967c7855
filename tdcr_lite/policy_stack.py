"""K policies of one configuration as one batched network: the stack that trains many seeds at the cost of a few.

A policy this small spends most of a training step on per-call overhead, not arithmetic (a BPTT step is N_p
small matrix products through the policy and the surrogate). K policies that share a configuration and the frozen
surrogate can share those calls: their weights are stacked along a new leading axis and the policy runs once per
step under `torch.func.vmap`, while the surrogate sees the K x B rows as one batch.

    stack = PolicyStack([policy_0, ..., policy_{K-1}])   # the policies keep their own parameters
    stack.bind()                                          # stack their current weights (after every optimiser step)
    delta = stack(obs, h, a_prev, ref)                    # rows k*B .. (k+1)*B - 1 are member k's batch

Gradients flow back through the stacking into each member's own parameters, so each member keeps its own
optimiser, its own gradient clipping and its own checkpoint (`train_policy.train_seeds`). Member k computes the
function policy_k computes alone; the batched products round differently in float32 (about 1e-7 relative).
With dropout > 0 each member draws its own masks, but from the stack's random stream, not the one it would use
alone.
"""
from __future__ import annotations

import copy

import torch
from torch.func import functional_call, vmap

from .policy import Policy


class PolicyStack:
    """A stack of K `Policy` modules of one `PolicyConfig` run as one. `config` is that configuration (what
    `bptt.rollout` reads: N_r, position-only)."""

    def __init__(self, policies: list):
        policies = list(policies)
        if not policies:
            raise ValueError("policies: a stack needs at least one policy")
        configs = {p.config for p in policies}
        if len(configs) != 1:
            raise ValueError(f"policies: a stack needs one PolicyConfig, got {len(configs)} different ones")
        first = dict(policies[0].named_buffers())
        for k, p in enumerate(policies[1:], 1):
            if any(not torch.equal(b, first[n]) for n, b in p.named_buffers()):
                raise ValueError(f"policies: member {k} has other normalisation statistics than member 0; a "
                                 "stack shares one (the same training split)")
        self.policies, self.config = policies, policies[0].config
        self._shape = copy.deepcopy(policies[0]).to("meta")  # the architecture only; weights come from bind()
        self._params, self._buffers = {}, first
        self.bind()

    def __len__(self) -> int:
        return len(self.policies)

    def bind(self) -> None:
        """Stack the members' current weights (K, ...): call after every optimiser step, before the next forward."""
        members = [dict(p.named_parameters()) for p in self.policies]
        self._params = {name: torch.stack([m[name] for m in members]) for name in members[0]}

    def train(self, mode: bool = True) -> "PolicyStack":
        self._shape.train(mode)
        for p in self.policies:
            p.train(mode)
        return self

    def eval(self) -> "PolicyStack":
        return self.train(False)

    def _one(self, params, buffers, obs, h, a_prev, ref):
        return functional_call(self._shape, (params, buffers), (obs, h, a_prev, ref))

    def __call__(self, obs, h, a_prev, ref) -> torch.Tensor:
        """obs (K*B, 24), h (K*B, state_dim), a_prev (K*B, 9), ref (K*B, N_r, 3|6) -> Delta a (K*B, 9) mm/s; rows
        k*B .. (k+1)*B - 1 go through member k."""
        k = len(self.policies)
        if obs.shape[0] % k:
            raise ValueError(f"obs: {obs.shape[0]} rows do not split into {k} members' batches")
        split = [x.reshape(k, -1, *x.shape[1:]) for x in (obs, h, a_prev, ref)]
        out = vmap(self._one, in_dims=(0, None, 0, 0, 0, 0), randomness="different")(self._params, self._buffers,
                                                                                      *split)
        return out.reshape(-1, out.shape[-1])
