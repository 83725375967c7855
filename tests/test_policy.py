import dataclasses

import numpy as np
import pytest
import torch

from tdcr_lite import checkpoint, data, trajectories
from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.evaluation import track
from tdcr_lite.policy import Policy, PolicyConfig
from tdcr_lite.surrogate import Surrogate, SurrogateConfig
from tdcr_lite.deployment import PolicyController
from tdcr_lite.policy import load_policy, save_policy
from tdcr_lite.train_policy import PolicyTrainConfig, train

PCFG = PolicyConfig(hidden=16, layers=1, lookahead=4, state_dim=8)
TCFG = PolicyTrainConfig(iterations=4, batch_size=3, warmup_steps=5, horizon_steps=6, val_every=2, val_windows=4,
                         checkpoint_every=2)


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=6, duration_s=3.0, seed=6)))


@pytest.fixture(scope="module")
def sur(tiny):
    return Surrogate(SurrogateConfig(hidden=8, head_hidden=8), data.normalization(tiny, [0, 1, 2])).eval()


@pytest.mark.parametrize("variant", [{}, {"use_state": False}, {"position_only": True},
                                     {"reference_encoding": "relative"}])
def test_training_runs_for_each_variant_and_round_trips(tiny, sur, tmp_path, variant):
    cfg = dataclasses.replace(PCFG, **variant)
    policy, history = train(tiny, sur, cfg, TCFG, tmp_path / "p.pt", progress=False)
    assert len(history["train_objective"]) == 4 and np.isfinite(history["train_objective"]).all()
    assert all(p.grad is None for p in sur.parameters())  # the surrogate stayed frozen
    back, payload = load_policy(tmp_path / "p.pt")
    obs, h, a = torch.randn(2, 24), torch.randn(2, 8), torch.randn(2, 9)
    ref = torch.randn(2, 4, cfg.reference_dim)
    assert torch.equal(back(obs, h, a, ref), policy(obs, h, a, ref))
    assert payload["meta"]["configs"]["policy"] == dataclasses.asdict(cfg)


def test_resume_continues_the_same_run(tiny, sur, tmp_path):
    _, a = train(tiny, sur, PCFG, TCFG, tmp_path / "a.pt", progress=False)
    train(tiny, sur, PCFG, TCFG, tmp_path / "b.pt", stop_after=2, progress=False)
    _, b = train(tiny, sur, PCFG, TCFG, tmp_path / "b.pt", progress=False)
    assert a["train_objective"] == b["train_objective"]
    with pytest.raises(checkpoint.CheckpointError, match="another model or training configuration"):
        train(tiny, sur, dataclasses.replace(PCFG, hidden=8), TCFG, tmp_path / "b.pt", progress=False)
    torch.manual_seed(1)  # a surrogate of the same configuration, other weights: its training state is not b's
    other = Surrogate(sur.config, data.normalization(tiny, [0, 1, 2])).eval()
    with pytest.raises(checkpoint.CheckpointError, match="was trained on another surrogate"):
        train(tiny, other, PCFG, TCFG, tmp_path / "b.pt", progress=False)


def test_corrupt_policy_checkpoint_is_rejected(tiny, tmp_path):
    norm = data.normalization(tiny, [0, 1])
    path = save_policy(tmp_path / "p.pt", Policy(PCFG, norm))
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(checkpoint.CheckpointError, match="unreadable checkpoint"):
        load_policy(path)


def test_every_deployed_action_satisfies_the_constraint(tiny, sur):
    torch.manual_seed(0)
    policy = Policy(PCFG, data.normalization(tiny, [0, 1]))
    with torch.no_grad():
        policy.net[-1].weight.mul_(200.0)  # an aggressive policy, to hit the limits
    result = track(PolicyController(policy, sur), trajectories.letter("line", 58.0), settle_s=0.5)
    a = torch.as_tensor(result.actions)
    assert a.abs().max() <= MAX_MOTOR_SPEED_MM_S + 1e-6
    assert a.view(-1, 3, 3).sum(-1).abs().max() < 1e-4
    assert np.isfinite(result.position_mm)


def test_surrogate_as_plant_follows_its_own_predictions(tiny, sur):
    """With a zero head the surrogate predicts no motion: the model-measured run must stand still at the
    settled pose, whatever the controller does (and the robot-measured run, with the same controller, moves)."""
    from tdcr_lite.evaluation import track_on_surrogate
    from tdcr_lite.jacobian import JacobianController

    frozen = Surrogate(sur.config, data.normalization(tiny, [0, 1, 2])).eval()
    torch.nn.init.zeros_(frozen.head[-1].weight)
    torch.nn.init.zeros_(frozen.head[-1].bias)
    ref = trajectories.letter("line", 58.0)
    model_run = track_on_surrogate(JacobianController(), ref, frozen, settle_s=0.5)
    assert np.allclose(model_run.tip_mm, model_run.tip_mm[0], atol=1e-4)
    robot_run = track(JacobianController(), ref, settle_s=0.5)
    assert np.ptp(robot_run.tip_mm, axis=0).max() > 50.0 and model_run.position_mm > robot_run.position_mm


def test_deployed_state_is_the_training_warm_up_over_the_last_real_steps(tiny, sur):
    """h_t on the robot = the surrogate filtered from zero over the last N_i - 1 real (o, a) pairs (bptt.warm_start)."""
    policy = Policy(PCFG, data.normalization(tiny, [0, 1]))
    ctrl = PolicyController(policy, sur, warmup_steps=4)
    obs = torch.as_tensor(tiny.obs[:8])
    ref = torch.zeros(10, 6)
    actions = [ctrl.act(obs[k:k + 1], ref, 0) for k in range(7)]
    h = ctrl.estimator.state(1, ctrl.prev)  # the state for o_7, from pairs 4..6
    deployed = ctrl.surrogate  # the float64 copy the controller runs
    pairs_o, pairs_a = obs[4:7][None].double(), torch.cat(actions[4:7])[None]
    assert torch.allclose(h, deployed.filter(pairs_o, pairs_a), rtol=0, atol=1e-12)
    assert not torch.allclose(h, deployed.filter(obs[:7][None].double(), torch.cat(actions)[None]), atol=1e-4)
    with pytest.raises(ValueError, match="warmup_steps"):
        PolicyController(policy, sur, warmup_steps=1)


def test_deployment_runs_float64_copies_and_leaves_the_trained_models_as_they_are(tiny, sur):
    """The closed loop runs in float64 (a stored number repeats across CPUs); training keeps its float32 models."""
    policy = Policy(PCFG, data.normalization(tiny, [0, 1]))
    ctrl = PolicyController(policy, sur, warmup_steps=4)
    assert all(p.dtype == torch.float64 for m in (ctrl.policy, ctrl.surrogate) for p in m.state_dict().values())
    assert all(p.dtype == torch.float32 for m in (policy, sur) for p in m.state_dict().values())
    assert all(torch.equal(a.double(), b) for a, b in zip(policy.state_dict().values(), ctrl.policy.state_dict().values()))
    assert ctrl.act(torch.as_tensor(tiny.obs[:2]), torch.zeros(10, 6), 0).dtype == torch.float64


def test_training_windows_read_their_own_base_path(tiny):
    """"Dataset Ref" windows read the commanded references, the augmented ones the measured poses: with the
    commanded references moved 1000 mm away, only the windows that read them move."""
    from tdcr_lite.robot import POSE_SLICE
    from tdcr_lite.train_policy import make_window

    moved = data.Dataset(**{**tiny.arrays(), "reference": tiny.reference + np.float32(1000.0)}, meta=tiny.meta)
    starts = np.array([0, 17, 40])
    rows = starts[:, None] + TCFG.warmup_steps - 1 + np.arange(1 + TCFG.horizon_steps + 3)

    def window(ds, **kw):
        cfg = dataclasses.replace(TCFG, **kw)
        return make_window(ds, starts, cfg, 4, False, seed=3).references.double()

    commanded = window(moved, augment=False, reference="commanded")
    np.testing.assert_allclose(commanded.numpy(), moved.reference[rows[:, :-1]], atol=1e-3)  # T*_t+1 ... unshifted
    measured = window(moved, augment=False, reference="measured")
    np.testing.assert_allclose(measured.numpy(), tiny.obs[rows[:, 1:]][..., POSE_SLICE], atol=1e-4)
    augmented = window(moved, augment=True, reference="measured")
    assert (augmented - window(tiny, augment=True, reference="measured")).abs().max() == 0
    assert (window(moved, augment=True, reference="commanded") - augmented).abs()[..., :3].min() > 900
    with pytest.raises(ValueError, match="PolicyTrainConfig.reference"):
        PolicyTrainConfig(reference="planned")


def test_the_reference_encoding_round_trips_and_a_checkpoint_without_it_is_refused(tiny, tmp_path):
    norm = data.normalization(tiny, [0, 1])
    torch.manual_seed(0)
    absolute = Policy(PCFG, norm)
    assert PCFG.reference_encoding == "absolute"  # the paper's standardised inputs are the default
    relative = Policy(dataclasses.replace(PCFG, reference_encoding="relative"), norm)
    relative.load_state_dict(absolute.state_dict())
    obs, h, a = torch.as_tensor(tiny.obs[:2]), torch.randn(2, 8), torch.randn(2, 9)
    ref = torch.as_tensor(tiny.obs[5:9, 18:24])[None].expand(2, 4, 6)
    assert not torch.allclose(absolute(obs, h, a, ref), relative(obs, h, a, ref))
    back, _ = load_policy(save_policy(tmp_path / "a.pt", absolute))
    assert back.config.reference_encoding == "absolute" and torch.equal(back(obs, h, a, ref), absolute(obs, h, a, ref))
    payload = checkpoint.load(tmp_path / "a.pt", "tdcr_lite.policy", 1)
    del payload["config"]["reference_encoding"]  # a default never stands in for what a policy was trained with
    checkpoint.save(tmp_path / "old.pt", payload)
    with pytest.raises(checkpoint.CheckpointError, match=r"lacks \['reference_encoding'\]"):
        load_policy(tmp_path / "old.pt")
    with pytest.raises(ValueError, match="reference_encoding"):
        PolicyConfig(reference_encoding="egocentric")
