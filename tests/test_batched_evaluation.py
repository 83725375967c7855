"""The batched closed loop (`evaluation.track_many`) reproduces each run made alone (`evaluation.track`)."""
import pytest
import torch

from tdcr_lite import trajectories
from tdcr_lite.evaluation import track, track_many, track_many_on_surrogate, track_on_surrogate
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.training import shipped_surrogate
from tdcr_lite.deployment import PolicyController
from tdcr_lite.policy import load_policy

SETTLE_S = 0.4  # s: short runs; the protocol is the same as Table I's


def cut(name: str, speed: float, steps: int) -> trajectories.Reference:
    """The first `steps` poses of a letter: a short reference."""
    ref = trajectories.letter(name, speed)
    return trajectories.Reference(f"{name}[:{steps}]", speed, ref.poses[:steps], ref.config[:steps])


@pytest.fixture(scope="module")
def refs():
    return [cut("line", 58.0, 60), cut("T", 38.0, 35), cut("O", 23.0, 48)]  # ragged lengths


@pytest.fixture(scope="module")
def policy64():
    """The shipped augmented policy and its surrogate in float64, where batch and batch of one agree to rounding."""
    model = shipped_surrogate().double()
    policy, payload = load_policy(artefacts.CHECKPOINTS["augmented"])
    return PolicyController(policy.double(), model, payload["meta"]["configs"]["train"]["warmup_steps"]), model


def assert_same_runs(batched, alone, tol_mm=1e-9):
    assert [r.steps for r in batched] == [r.steps for r in alone]
    for b, a in zip(batched, alone):
        assert abs(b.position_mm - a.position_mm) <= tol_mm
        assert abs(b.orientation_deg - a.orientation_deg) <= tol_mm
        assert abs(b.tip_mm - a.tip_mm).max() <= tol_mm


def test_jacobian_batch_equals_each_run_alone(refs):
    ctrl = JacobianController(JacobianConfig(mode="hybrid", gain_per_s=5.0, damping=0.1))
    batched = track_many(ctrl, refs, settle_s=SETTLE_S)
    assert [r.steps for r in batched] == [len(r.poses) - 1 for r in refs]
    assert_same_runs(batched, [track(ctrl, r, settle_s=SETTLE_S) for r in refs])


def test_policy_batch_equals_each_run_alone_in_float64(refs, policy64):
    ctrl, _ = policy64
    assert_same_runs(track_many(ctrl, refs, settle_s=SETTLE_S), [track(ctrl, r, settle_s=SETTLE_S) for r in refs])


def test_surrogate_plant_batch_equals_each_run_alone_in_float64(refs, policy64):
    ctrl, model = policy64
    batched = track_many_on_surrogate(ctrl, refs, model, settle_s=SETTLE_S)
    assert_same_runs(batched, [track_on_surrogate(ctrl, r, model, settle_s=SETTLE_S) for r in refs])


def test_one_jacobian_configuration_per_run_equals_each_controller_alone(refs):
    configs = [JacobianConfig(mode="feedforward"), JacobianConfig(mode="feedback", gain_per_s=10.0, damping=0.3),
               JacobianConfig(mode="hybrid", gain_per_s=2.0, damping=0.1, rotation_weight_mm_per_rad=50.0)]
    ref = refs[0]
    batched = track_many(JacobianController(configs), [ref] * 3, settle_s=SETTLE_S)
    assert_same_runs(batched, [track(JacobianController(c), ref, settle_s=SETTLE_S) for c in configs])
    assert len({round(r.position_mm, 6) for r in batched}) == 3  # three different controllers
    with pytest.raises(ValueError, match="3 configurations for a batch of 2"):
        track_many(JacobianController(configs), [ref] * 2, settle_s=SETTLE_S)


def test_sessions_and_seeds_per_run(refs):
    ctrl = JacobianController(JacobianConfig(mode="feedback", gain_per_s=5.0))
    ref = refs[1]
    batched = track_many(ctrl, [ref, ref], session_id=[0, 3], seed=[2000, 11], settle_s=SETTLE_S)
    alone = [track(ctrl, ref, session_id=s, seed=k, settle_s=SETTLE_S) for s, k in ((0, 2000), (3, 11))]
    assert_same_runs(batched, alone)
    assert batched[0].position_mm != batched[1].position_mm
    with pytest.raises(ValueError, match="session_id: expected one int or one per reference"):
        track_many(ctrl, [ref, ref], session_id=[0, 1, 2])
    with pytest.raises(ValueError, match="at least one reference"):
        track_many(ctrl, [])


def test_a_policy_controller_broadcasts_one_reference_over_the_batch(policy64):
    ctrl, _ = policy64
    ref = torch.as_tensor(cut("line", 38.0, 20).poses)
    obs = torch.zeros(2, 24, dtype=torch.float64)
    obs[:, 18:] = ref[0]
    ctrl.reset()
    one = ctrl.act(obs, ref, 0)
    ctrl.reset()
    assert torch.equal(ctrl.act(obs, ref[None].expand(2, -1, -1), 0), one)
