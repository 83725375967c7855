"""K policies of one configuration trained as one batched network: many training seeds at the cost of a few.

A policy this small spends most of a training step on per-call overhead, not arithmetic (a BPTT step is N_p
small matrix products through the policy and the surrogate). K policies that share a configuration and the frozen
surrogate can share those calls: their weights are stacked along a new leading axis and the policy runs once per
step under `torch.func.vmap`, while the surrogate sees the K x B rows as one batch.

    stack = PolicyStack([policy_0, ..., policy_{K-1}])   # the policies keep their own parameters
    stack.bind()                                          # stack their current weights (after every optimiser step)
    delta = stack(obs, h, a_prev, ref)                    # rows k*B .. (k+1)*B - 1 are member k's batch

Gradients flow back through the stacking into each member's own parameters, so each member keeps its own
optimiser, its own gradient clipping and its own checkpoint (`train_seeds`). Member k computes the
function policy_k computes alone; the batched products round differently in float32 (about 1e-7 relative).
With dropout > 0 each member draws its own masks, but from the stack's random stream, not the one it would use
alone.
"""
from __future__ import annotations

import contextlib
import copy
from dataclasses import replace
from pathlib import Path

import torch
from torch.func import functional_call, vmap
from tqdm.auto import tqdm

from tdcr_lite import bptt
from tdcr_lite.atomic import exclusive
from tdcr_lite.train_policy import begin, last_path, make_window, train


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


def train_seeds(dataset, surrogate, policy_config, cfg, seeds, outs, *, resume: bool = True,
                stop_after: int | None = None, progress: bool = True) -> list:
    """Train (or resume) one policy per seed together, as one stack: member k is `train_policy.train` with
    cfg.seed = seeds[k] writing outs[k], in the same checkpoint format, with its own initial weights, windows,
    augmentation draws, optimiser and clipping (`train_policy.Run`); only the forward and backward passes are
    shared. A single seed is `train_policy.train` itself. Every member must resume from the same iteration (or be
    finished). Returns [(best policy, history)] in the order of seeds."""
    seeds, outs = [int(s) for s in seeds], [Path(o) for o in outs]
    if not seeds or len(seeds) != len(outs):
        raise ValueError(f"seeds, outs: expected one output per seed, got {len(seeds)} seeds and {len(outs)} outputs")
    if len(set(seeds)) != len(seeds) or len({o.resolve() for o in outs}) != len(outs):
        raise ValueError(f"seeds {seeds}, outs: each seed and each output must appear once")
    if len(seeds) == 1:
        return [train(dataset, surrogate, policy_config, replace(cfg, seed=seeds[0]), outs[0], resume=resume,
                      stop_after=stop_after, progress=progress)]
    with contextlib.ExitStack() as held:
        for out in outs:
            held.enter_context(exclusive(out))
        surrogate = bptt.frozen(surrogate)
        runs = [begin(dataset, surrogate, policy_config, replace(cfg, seed=s), out, resume=resume,
                      meta={"stack_seeds": seeds}) for s, out in zip(seeds, outs)]
        running = [r for r in runs if r.start < cfg.iterations]
        if len({r.start for r in running}) > 1:
            raise ValueError("resume: the members' saved states are at iterations "
                             + ", ".join(f"{last_path(r.out)} {r.start}" for r in running)
                             + "; a stack resumes together: train them one at a time, or start afresh (resume=False)")
        if running and _loop(running, dataset, surrogate, stop_after, progress):  # interrupted: resumable
            return [(r.policy.eval(), r.history) for r in runs]
        return [r.finish() for r in runs]


def _joined(windows: list) -> bptt.Window:
    """The members' windows as one batch, member k's rows after member k - 1's."""
    return bptt.Window(*(torch.cat(parts) for parts in zip(*((w.obs, w.actions, w.references) for w in windows))))


def _objectives(roll: bptt.Rollout, k: int, discount: float) -> list:
    """Eq. (7) per member from a stacked rollout's costs (k*B, N_p)."""
    return list(bptt.objective(roll.costs.reshape(k, -1, roll.costs.shape[-1]), discount))


def _loop(runs: list, dataset, surrogate, stop_after: int | None, progress: bool) -> bool:
    """`train_policy.train`'s loop for every run at once (they start at the same iteration): each member's windows
    sampled as `train` samples them, one batched rollout, each member's own optimiser step. Returns whether
    stop_after interrupted it."""
    cfg, k, first = runs[0].cfg, len(runs), runs[0]
    net = PolicyStack([r.policy for r in runs])
    weights, lookahead, position_only = cfg.weights(), net.config.lookahead, net.config.position_only
    val_window = _joined([r.val_window for r in runs])
    net.train()
    bar = tqdm(range(first.start, cfg.iterations), initial=first.start, total=cfg.iterations, disable=not progress,
               desc=f"policy x {k}")
    for it in bar:
        windows = [make_window(dataset, r.rng.choice(r.train_starts, cfg.batch_size), r.cfg, lookahead,
                               position_only, seed=int(r.rng.integers(2**31))) for r in runs]
        net.bind()
        objectives = _objectives(bptt.rollout(net, surrogate, _joined(windows), cfg.horizon_steps, weights), k,
                                 weights.discount)
        for r in runs:
            r.opt.zero_grad(set_to_none=True)
        torch.stack(objectives).sum().backward()  # members share no weight: each gets its own gradient
        for r, objective in zip(runs, objectives):
            r.clip(it, objective)
        done = it + 1
        for r, objective in zip(runs, objectives):
            r.opt.step()
            r.sched.step()
            r.record(done, objective)
        if first.validates(done):
            net.eval()
            net.bind()
            with torch.no_grad():
                vals = [float(v) for v in _objectives(bptt.rollout(net, surrogate, val_window, cfg.horizon_steps,
                                                                   weights), k, weights.discount)]
            net.train()
            for r, val in zip(runs, vals):
                r.validated(done, val)
            bar.set_postfix(val=f"{min(vals):.3f}")
        if first.saves(done, stop_after):
            for r in runs:
                r.save_state(done)
        if first.interrupted(done, stop_after):
            bar.close()
            return True
    return False


# ------------------------------------------------------------------ a set of policies, grouped into stacks
def stack_key(name: str, pcfg, tcfg, kind: str):
    """What groups policies into one stack: everything but the training seed."""
    return pcfg, replace(tcfg, seed=0), kind


def train_stacks(configs: dict, data_path=None, progress: bool = True, resume: bool = True,
                 surrogates: dict | None = None) -> dict:
    """`training.train_configs` with the entries that differ only in their training seed trained together, one
    stack each (`train_seeds`); {name: training history}. A stacked member departs from the same policy trained
    alone by float32 rounding, compounding over the iterations."""
    from tdcr_lite.paper.training import prepared

    dataset, entries = prepared(configs, data_path, surrogates)
    groups = {}
    for name, (path, pcfg, tcfg, kind, model) in entries.items():
        groups.setdefault(stack_key(name, pcfg, tcfg, kind), []).append((name, path, pcfg, tcfg, model))
    histories = {}
    for members in groups.values():
        _, _, pcfg, tcfg, model = members[0]
        trained = train_seeds(dataset, model, pcfg, tcfg, [m[3].seed for m in members], [m[1] for m in members],
                              resume=resume, progress=progress)
        histories.update({m[0]: history for m, (_, history) in zip(members, trained)})
    return histories


def train_stack_task(data_path, configs: dict, surrogates: dict, *_after) -> dict:
    """A task of `stack_graph`: train (or resume, or find finished) one stack; {"policies": {name: record}}."""
    from tdcr_lite.paper.retrain import records

    train_stacks(configs, data_path, progress=False, surrogates=surrogates)
    return records(configs)


def stack_graph(data_path=None, **graph_options) -> dict:
    """`retrain.training_graph` with one task per stack (the policies that differ only in their seed)."""
    from tdcr_lite.paper.retrain import training_graph

    return training_graph(data_path, group=stack_key, trainer=train_stack_task, **graph_options)
