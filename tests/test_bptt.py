import dataclasses

import numpy as np
import pytest
import torch

from tdcr_lite import bptt, data, surrogate
from tdcr_lite.course import gradients
from tdcr_lite.course.exercises import stepwise_objective
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.policy import Policy, PolicyConfig
from tdcr_lite.surrogate import Surrogate, SurrogateConfig


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=3, duration_s=6.0, seed=3)))


@pytest.fixture(scope="module")
def setup64(tiny):
    """A small float64 surrogate and policy, and a batch of two windows with a shifted reference."""
    norm = data.normalization(tiny, [0, 1])
    torch.manual_seed(0)
    sur = bptt.frozen(Surrogate(SurrogateConfig(hidden=8, head_hidden=8, dropout=0.0), norm).double())
    pol = Policy(PolicyConfig(hidden=8, layers=1, lookahead=3, state_dim=8), norm).double()
    win = bptt.sample_windows(tiny, [0, 1, 2], 2, 5, 6, 3, seed=1, dtype=torch.float64, reference_offset_mm=[5.0, -3.0, 2.0])
    return sur, pol, win


def test_autograd_matches_central_finite_differences(setup64):
    sur, pol, win = setup64
    errors = gradients.finite_difference_errors(pol, sur, win, 6, directions=4)
    assert len(errors) == 4 and max(errors) <= 1e-5


def test_explicit_sum_over_paths_matches_autograd(setup64):
    sur, pol, win = setup64
    g = gradients.policy_gradient(pol, sur, win, 6)
    ex = gradients.explicit_gradient(pol, sur, win, 6)
    assert (ex["gradient"] - g).norm() <= 1e-8 * g.norm()
    assert torch.allclose(ex["by_lag"].sum(0), ex["gradient"], atol=1e-12)
    assert torch.all(ex["terms"].triu(1) == 0)  # no path from an action to an earlier error


def test_explicit_gradient_with_discount(setup64):
    sur, pol, win = setup64
    w = bptt.CostWeights(discount=0.8)
    g = gradients.policy_gradient(pol, sur, win, 6, w)
    assert (gradients.explicit_gradient(pol, sur, win, 6, w)["gradient"] - g).norm() <= 1e-8 * g.norm()
    assert not torch.allclose(g, gradients.policy_gradient(pol, sur, win, 6))


def test_motion_penalty_adds_beta_a_squared_and_explicit_gradient_agrees(setup64):
    sur, pol, win = setup64
    w = bptt.CostWeights(motion=1e-3)
    r0, r1 = bptt.rollout(pol, sur, win, 6), bptt.rollout(pol, sur, win, 6, w)
    a = torch.stack(r1.actions, 1)  # (B, N_p, 9): the same actions (the cost does not change the policy)
    assert torch.allclose(r1.costs - r0.costs, 1e-3 * (a ** 2).sum(-1), atol=1e-10)
    g = gradients.policy_gradient(pol, sur, win, 6, w)
    assert (gradients.explicit_gradient(pol, sur, win, 6, w)["gradient"] - g).norm() <= 1e-8 * g.norm()
    assert not torch.allclose(g, gradients.policy_gradient(pol, sur, win, 6))
    with pytest.raises(ValueError, match="needs the action"):
        bptt.step_cost(r1.predictions[:, 0], win.references[:, 0], a[:, 0], w)


def test_surrogate_frozen_but_gradients_flow_through_it(setup64):
    sur, pol, win = setup64
    pol.zero_grad()
    # Only the tracking error: any policy gradient must have come through the surrogate.
    w = bptt.CostWeights(action=0.0)
    r = bptt.rollout(pol, sur, win, 6, w)
    r.objective.backward()
    assert all(p.grad is None for p in sur.parameters())
    assert not sur.training
    grads = torch.cat([p.grad.flatten() for p in pol.parameters()])
    assert grads.norm() > 0
    first_action = torch.autograd.grad(bptt.rollout(pol, sur, win, 6, w).objective, pol.parameters(), allow_unused=True)
    assert all(g is not None for g in first_action)


def test_score_function_variance_at_least_10x_the_analytic_one():
    ds = data.load("data_sample/tdcr_sample.npz")
    split = data.split_sessions(ds.session_ids)
    sur = bptt.frozen(surrogate.load("data_sample/surrogate_tiny.pt")[0])
    torch.manual_seed(0)
    pol = Policy(PolicyConfig(hidden=32, layers=2, lookahead=10, state_dim=128), data.normalization(ds, split["train"]))
    windows = [bptt.sample_windows(ds, split["train"], 8, 20, 30, 10, seed=k, reference_offset_mm=[5, 0, 0])
               for k in range(12)]
    res = gradients.compare_estimators(pol, sur, windows, 30, noise_std=0.5)
    assert res["ratio"] >= 10.0, res["ratio"]


def test_lag_profile_and_bad_input(setup64):
    sur, pol, win = setup64
    profile = gradients.action_lag_profile(pol, sur, win, 6)
    assert profile.shape == (6,) and torch.isfinite(profile).all() and profile[0] > 0
    short = dataclasses.replace(win, references=win.references[:, :4])
    with pytest.raises(ValueError, match="need 8 steps"):
        bptt.rollout(pol, sur, short, 6)


def test_policy_actions_satisfy_the_constraint(setup64):
    sur, pol, win = setup64
    with torch.no_grad():
        for p in pol.parameters():
            p.mul_(50.0)  # a wild policy
        r = bptt.rollout(pol, sur, win, 6)
        for p in pol.parameters():
            p.div_(50.0)
    a = torch.stack(r.actions)
    assert a.abs().max() <= 4 * np.pi + 1e-9
    assert torch.allclose(a.view(*a.shape[:-1], 3, 3).sum(-1), torch.zeros(1, dtype=a.dtype), atol=1e-9)


@pytest.mark.parametrize("weights", [bptt.CostWeights(), bptt.CostWeights(discount=0.8, motion=1e-3)])
def test_rollout_gradient_equals_the_stepwise_loop(setup64, weights):
    sur, pol, win = setup64
    params = list(pol.parameters())
    lean = bptt.rollout(pol, sur, win, 6, weights).objective
    plain = stepwise_objective(pol, sur, win, 6, weights)
    g_lean = torch.cat([g.flatten() for g in torch.autograd.grad(lean, params)])
    g_plain = torch.cat([g.flatten() for g in torch.autograd.grad(plain, params)])
    assert lean.item() == pytest.approx(plain.item(), rel=1e-12)
    assert (g_lean - g_plain).norm() <= 1e-6 * g_plain.norm()
    assert g_plain.norm() > 0
