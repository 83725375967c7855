"""A stack of policies trained together (`studies.policy_stack`: `train_seeds`, `PolicyStack`): each member is the
policy its seed trains alone, up to float32 rounding of the batched products."""
import dataclasses

import numpy as np
import pytest
import torch

from tdcr_lite import checkpoint, data, train_policy
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.policy import Policy, PolicyConfig
from studies import policy_stack
from studies.policy_stack import PolicyStack, train_seeds
from tdcr_lite.surrogate import Surrogate, SurrogateConfig
from tdcr_lite.policy import load_policy
from tdcr_lite.train_policy import PolicyTrainConfig, last_path, train

PCFG = PolicyConfig(hidden=16, layers=2, lookahead=4, state_dim=8)
TCFG = PolicyTrainConfig(iterations=10, batch_size=3, warmup_steps=5, horizon_steps=6, val_every=5, val_windows=4,
                         checkpoint_every=5)
QUIET = {"progress": False}
# A stacked member departs from its seed alone only by float32 rounding: measured 1e-6 relative over the shipped
# configuration's first 10 iterations (`python benchmarks/policy_stack.py`); 1e-4 is what the stack promises.
STACK_RELATIVE = 1e-4


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=6, duration_s=3.0, seed=6)))


@pytest.fixture(scope="module")
def sur(tiny):
    torch.manual_seed(0)
    return Surrogate(SurrogateConfig(hidden=8, head_hidden=8), data.normalization(tiny, [0, 1, 2])).eval()


def recorded_windows(monkeypatch) -> list:
    """Every make_window call's (rows, augmentation seed) from now on."""
    calls, original = [], train_policy.make_window

    def spy(dataset, starts, cfg, lookahead, position_only, seed, device="cpu"):
        calls.append((tuple(int(s) for s in starts), int(seed)))
        return original(dataset, starts, cfg, lookahead, position_only, seed, device)

    monkeypatch.setattr(train_policy, "make_window", spy)
    monkeypatch.setattr(policy_stack, "make_window", spy)
    return calls


def test_each_member_samples_exactly_the_windows_and_draws_its_seed_samples_alone(tiny, sur, tmp_path, monkeypatch):
    seeds = [0, 7]
    calls = recorded_windows(monkeypatch)
    train_seeds(tiny, sur, PCFG, TCFG, seeds, [tmp_path / f"s{s}.pt" for s in seeds], **QUIET)
    k = len(seeds)  # each member's validation windows come first, the same for every member
    stacked, validation = calls[k:], calls[0]
    assert calls[:k] == [validation] * k
    alone = {}
    for s in seeds:
        calls.clear()
        train(tiny, sur, PCFG, dataclasses.replace(TCFG, seed=s), tmp_path / f"a{s}.pt", **QUIET)
        assert calls[0] == validation
        alone[s] = calls[1:]
    assert len(stacked) == len(seeds) * TCFG.iterations
    for k, s in enumerate(seeds):  # per iteration, member k's windows come k-th
        assert stacked[k::len(seeds)] == alone[s]
    assert alone[0] != alone[7]  # the seeds do draw differently


def test_each_member_trains_like_its_seed_alone_and_writes_a_policy_checkpoint(tiny, sur, tmp_path):
    seeds = [0, 1, 2]
    stacked = train_seeds(tiny, sur, PCFG, TCFG, seeds, [tmp_path / f"s{s}.pt" for s in seeds], **QUIET)
    for s, (policy, history) in zip(seeds, stacked):
        _, alone = train(tiny, sur, PCFG, dataclasses.replace(TCFG, seed=s), tmp_path / f"a{s}.pt", **QUIET)
        for key in ("train_objective", "val_objective"):
            assert np.allclose(history[key], alone[key], rtol=STACK_RELATIVE, atol=0), (s, key)
        back, payload = load_policy(tmp_path / f"s{s}.pt")
        assert payload["meta"]["configs"]["train"]["seed"] == s and payload["meta"]["stack_seeds"] == seeds
        assert payload["meta"]["iterations_total"] == TCFG.iterations
        assert checkpoint.state_digest(back.state_dict()) == checkpoint.state_digest(policy.state_dict())
    assert stacked[0][1]["train_objective"] != stacked[1][1]["train_objective"]


def test_an_interrupted_stack_resumes_to_the_same_members(tiny, sur, tmp_path):
    seeds = [0, 1]
    whole = train_seeds(tiny, sur, PCFG, TCFG, seeds, [tmp_path / f"w{s}.pt" for s in seeds], **QUIET)
    outs = [tmp_path / f"r{s}.pt" for s in seeds]
    train_seeds(tiny, sur, PCFG, TCFG, seeds, outs, stop_after=5, **QUIET)
    resumed = train_seeds(tiny, sur, PCFG, TCFG, seeds, outs, **QUIET)
    for (a, ha), (b, hb) in zip(whole, resumed):
        assert ha["train_objective"] == hb["train_objective"]
        assert checkpoint.state_digest(a.state_dict()) == checkpoint.state_digest(b.state_dict())


def test_a_stack_refuses_members_saved_at_different_iterations_and_repeated_seeds(tiny, sur, tmp_path):
    train(tiny, sur, PCFG, TCFG, tmp_path / "s0.pt", stop_after=5, **QUIET)
    with pytest.raises(ValueError, match=r"s0\.last\.pt 5.*s1\.last\.pt 0|a stack resumes together"):
        train_seeds(tiny, sur, PCFG, TCFG, [0, 1], [tmp_path / "s0.pt", tmp_path / "s1.pt"], **QUIET)
    assert not last_path(tmp_path / "s1.pt").exists()  # refused before any training
    with pytest.raises(ValueError, match="each seed and each output must appear once"):
        train_seeds(tiny, sur, PCFG, TCFG, [3, 3], [tmp_path / "a.pt", tmp_path / "b.pt"], **QUIET)
    with pytest.raises(ValueError, match="one output per seed"):
        train_seeds(tiny, sur, PCFG, TCFG, [3, 4], [tmp_path / "a.pt"], **QUIET)


def test_the_stack_computes_each_members_function_and_refuses_mixed_configurations(tiny):
    norm = data.normalization(tiny, [0, 1, 2])
    policies = []
    for s in range(3):
        torch.manual_seed(s)
        policies.append(Policy(PCFG, norm).eval())
    stack = PolicyStack(policies).eval()
    obs, h, a = torch.randn(6, 24), torch.randn(6, 8), torch.randn(6, 9)
    ref = torch.randn(6, 4, 6)
    out = stack(obs, h, a, ref)
    for k, p in enumerate(policies):
        rows = slice(2 * k, 2 * k + 2)
        assert torch.allclose(out[rows], p(obs[rows], h[rows], a[rows], ref[rows]), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="do not split into 3"):
        stack(obs[:5], h[:5], a[:5], ref[:5])
    with pytest.raises(ValueError, match="one PolicyConfig"):
        PolicyStack([policies[0], Policy(dataclasses.replace(PCFG, hidden=8), norm)])
    with pytest.raises(ValueError, match="other normalisation statistics"):
        PolicyStack([policies[0], Policy(PCFG, data.normalization(tiny, [3, 4, 5]))])
