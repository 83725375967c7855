import math

import numpy as np
import pytest
import torch

from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S, constrain_action
from tdcr_lite.collect import CollectionConfig, follow_motor_path
from tdcr_lite.kinematics import forward_kinematics
from tdcr_lite.robot import OBS_DIM, OBS_NAMES, OBS_SLICES, RobotParams, SyntheticTDCR, draw_sessions


def _random_actions(n, batch, seed=0, scale=8.0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, batch, 9, generator=g, dtype=torch.float64) * scale


def _run(robot, actions):
    return torch.stack([robot.step(a) for a in actions])


# ---------------------------------------------------------------- the action constraint
def test_constraint_zero_mean_per_group_bounded_and_idempotent():
    a = _random_actions(1, 500, scale=20.0)[0]
    c = constrain_action(a)
    assert torch.allclose(c.view(-1, 3, 3).sum(-1), torch.zeros(500, 3, dtype=torch.float64), atol=1e-12)
    assert c.abs().max() <= MAX_MOTOR_SPEED_MM_S + 1e-12
    assert torch.allclose(constrain_action(c), c, atol=1e-12)
    small = constrain_action(a * 1e-3)  # inside the limit: only centred, not rescaled
    centred = a * 1e-3 - (a * 1e-3).view(-1, 3, 3).mean(-1, keepdim=True).repeat_interleave(3, -1).view(-1, 9)
    assert torch.allclose(small, centred, atol=1e-15)
    # A rescaled command keeps its direction.
    big = constrain_action(a)
    cos = torch.nn.functional.cosine_similarity(big, centred, dim=-1)
    assert torch.allclose(cos, torch.ones_like(cos), atol=1e-12)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad,match", [
    (torch.full((2, 9), float("nan")), "NaN or inf"),
    (torch.tensor([[0.0] * 8 + [float("inf")], [0.0] * 9]), r"NaN or inf.*\[0\]"),
    (torch.zeros(2, 8), r"shape \(2, 9\)"),
    (torch.zeros(9), r"shape \(2, 9\)"),
    ("fast", "motor velocities"),
])
def test_bad_actions_raise_clear_errors(bad, match):
    robot = SyntheticTDCR(RobotParams(), [0, 1], seed=0)
    with pytest.raises(ValueError, match=match):
        robot.step(bad)
    assert robot.state.step == 0  # nothing was applied


def test_bad_reset_raises():
    robot = SyntheticTDCR(RobotParams(), [0], seed=0)
    with pytest.raises(ValueError, match="motor limits"):
        robot.reset(torch.full((9,), 500.0))


def test_bad_params_raise():
    with pytest.raises(ValueError, match="play_weights"):
        RobotParams(play_weights=(0.5, 0.2, 0.2, 0.2))
    with pytest.raises(ValueError, match="kinetic_friction"):
        RobotParams(static_friction_rad=0.001, kinetic_friction_rad=0.01)


# ---------------------------------------------------------------- shapes, limits, determinism
def test_observation_layout_and_limits():
    assert len(OBS_NAMES) == OBS_DIM == 24
    robot = SyntheticTDCR(RobotParams(), range(4), seed=0)
    obs = _run(robot, _random_actions(200, 4, scale=50.0))
    assert obs.shape == (200, 4, 24) and torch.isfinite(obs).all()
    limits = torch.tensor([45.0] * 3 + [90.0] * 3 + [135.0] * 3, dtype=torch.float64)
    assert (obs[..., OBS_SLICES["motor_mm"]].abs() <= limits + 1e-9).all()
    v = obs[..., OBS_SLICES["motor_velocity_mm_s"]]
    assert v.abs().max() <= MAX_MOTOR_SPEED_MM_S + 0.005 / 0.02 + 1e-9  # speed limit (plus one encoder tick)


def test_same_seed_same_data_different_seed_different_data():
    acts = _random_actions(100, 3)
    a = _run(SyntheticTDCR(RobotParams(), range(3), seed=5), acts)
    b = _run(SyntheticTDCR(RobotParams(), range(3), seed=5), acts)
    c = _run(SyntheticTDCR(RobotParams(), range(3), seed=6), acts)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


def test_one_seed_per_robot_replays_each_robot_alone():
    acts = _random_actions(60, 3)
    batch = _run(SyntheticTDCR(RobotParams(), [0, 4, 0], seed=[5, 5, 7]), acts)
    for b, (sid, seed) in enumerate([(0, 5), (4, 5), (0, 7)]):
        alone = _run(SyntheticTDCR(RobotParams(), [sid], seed=seed), acts[:, b:b + 1])
        assert torch.equal(batch[:, b:b + 1], alone)  # same physics, same noise stream, bit for bit
    assert not torch.equal(batch[:, 0], batch[:, 2])  # another seed, another noise stream
    assert SyntheticTDCR(RobotParams(), [0, 4, 0], seed=[5, 5, 7]).robot_seeds == [5, 5, 7]
    assert SyntheticTDCR(RobotParams(), [0, 4], seed=5).robot_seeds is None  # one stream for the batch
    with pytest.raises(ValueError, match="one per robot"):
        SyntheticTDCR(RobotParams(), [0, 1], seed=[1, 2, 3])


def test_dropping_the_last_robots_leaves_the_others_unchanged():
    acts = _random_actions(40, 3)
    robot = SyntheticTDCR(RobotParams(), [0, 1, 2], seed=[5, 6, 5])
    first = _run(robot, acts[:20])
    robot.keep_first(2)
    assert robot.batch_size == 2 and robot.state.motor_mm.shape == (2, 9)
    rest = _run(robot, acts[20:, :2])
    for b, (sid, seed) in enumerate([(0, 5), (1, 6)]):
        alone = _run(SyntheticTDCR(RobotParams(), [sid], seed=seed), acts[:, b:b + 1])
        assert torch.equal(torch.cat([first[:, b:b + 1], rest[:, b:b + 1]]), alone)
    with pytest.raises(ValueError, match="one seed per robot"):
        SyntheticTDCR(RobotParams(), [0, 1], seed=5).keep_first(1)
    with pytest.raises(ValueError, match="n must be in 1..2"):
        robot.keep_first(3)


def test_reset_replays_exactly():
    robot = SyntheticTDCR(RobotParams(), [0, 1], seed=1)
    acts = _random_actions(50, 2)
    first = _run(robot, acts)
    robot.reset()
    assert torch.equal(_run(robot, acts), first)


def test_different_sessions_have_different_drift():
    s = draw_sessions(RobotParams(), [0, 1, 2], seed=0)
    assert not np.allclose(s.offsets_mm[0], s.offsets_mm[1])
    assert not np.allclose(s.play_widths_mm[0], s.play_widths_mm[2])
    again = draw_sessions(RobotParams(), [2, 0], seed=0)  # a session's physics ignores its batch
    np.testing.assert_array_equal(again.offsets_mm[0], s.offsets_mm[2])
    # Same command, different session: a different tip.
    robot = SyntheticTDCR(RobotParams(), [0, 1], seed=0)
    acts = torch.zeros(100, 2, 9, dtype=torch.float64)
    acts[:, :, 0], acts[:, :, 1] = 6.0, -6.0
    _run(robot, acts)
    tips = robot.true_pose()[:, :3]
    assert (tips[0] - tips[1]).norm() > 1.0


# ---------------------------------------------------------------- the physics stages
def test_statics_satisfy_the_optimality_conditions_with_slack_tendons():
    robot = SyntheticTDCR(RobotParams(), range(64), seed=0)
    g = torch.Generator().manual_seed(3)
    q = torch.randn(64, 9, generator=g, dtype=torch.float64) * 20.0
    robot.taut = torch.ones(64, 9, dtype=torch.bool)
    xi = robot._statics(q)
    stretch = q + robot.pretension - xi @ robot.A.T
    grad = xi - robot.k_t * torch.clamp(stretch, min=0) @ robot.A  # gradient of the convex objective
    assert grad.abs().max() < 1e-9
    assert (~robot.taut).any(), "the test should include slack tendons"
    assert torch.equal(robot.taut, stretch > 0)


def test_backbone_mode_is_discretised_exactly():
    robot = SyntheticTDCR(RobotParams(), [0], seed=0)
    w = 2 * math.pi * robot.sessions.mode_frequency_hz[0]
    zeta = robot.sessions.mode_damping_ratio[0]
    wd = w * math.sqrt(1 - zeta**2)
    z = torch.zeros(1, 2, 1, dtype=torch.float64)
    u = 1.0
    for k in range(1, 60):
        z = robot.mode_phi @ z + robot.mode_gamma * u  # (1, 2, 2) @ (1, 2, 1) + (1, 2, 1)
        t = k * 0.02
        exact = 1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))
        assert z[0, 0, 0].item() == pytest.approx(exact, abs=1e-12)


def test_latency_and_noise_free_measurement(quiet_params):
    robot = SyntheticTDCR(quiet_params, range(6), seed=0)
    lat = robot.sessions.latency_steps
    lo, hi = quiet_params.latency_steps
    assert set(lat.tolist()) <= set(range(lo, hi + 1)) and len(set(lat.tolist())) > 1
    truth, meas = [], []
    for a in _random_actions(30, 6):
        meas.append(robot.step(a)[:, 18:24])
        truth.append(robot.true_pose())
    truth, meas = torch.stack(truth), torch.stack(meas)
    for b in range(6):
        k = int(lat[b])
        assert torch.allclose(meas[k:, b], truth[:-k, b], atol=1e-12)


def test_measurement_noise_has_the_stated_size():
    robot = SyntheticTDCR(RobotParams(), range(200), seed=0)
    hi = RobotParams().latency_steps[1]  # skip the start, where the latency buffer repeats the first sample
    meas = torch.stack([robot.step(torch.zeros(200, 9, dtype=torch.float64))[:, 18:21] for _ in range(hi + 5)])[hi:]
    resid = meas - meas.mean(0)  # static robot: the spread over time is the noise
    std = resid.std() * math.sqrt(5 / 4)
    assert 0.15 < std.item() < 0.25  # RobotParams.position_noise_mm = 0.2


def test_hidden_state_makes_the_robot_non_markovian_in_the_observation():
    """Two histories that end in the same motor lengths leave different tips (the core of the problem)."""
    robot = SyntheticTDCR(RobotParams(), [0, 0], seed=0)
    path = np.zeros((2, 201, 9))
    l_target = robot.nominal.motors(torch.tensor([0.0, 0.4, 0.0, 0.0, 0.0, 0.0], dtype=torch.float64)).numpy()
    for b, over in enumerate((1.5, 0.0)):
        path[b, 1:101] = np.linspace(0, 1, 101)[1:, None] * (over * l_target)[None]
        path[b, 101:] = path[b, 100] + np.linspace(0, 1, 101)[1:, None] * (l_target - path[b, 100])[None]
    tr = follow_motor_path(robot, path)
    assert np.abs(tr["obs"][0, -1, :9] - tr["obs"][1, -1, :9]).max() < 0.011  # same motors (encoder ticks)
    assert np.linalg.norm(tr["true_pose"][0, -1, :3] - tr["true_pose"][1, -1, :3]) > 2.0


def test_tendons_go_slack_in_ordinary_data():
    """Tendons only pull: hysteresis on reversals moves a group's common mode by about the pretension, so some
    tendons go slack during ordinary collection (about 1 % of tendon-steps)."""
    from tdcr_lite import collect as col
    from tdcr_lite.kinematics import home_config

    cfg, params = CollectionConfig(n_sessions=4, duration_s=30.0), RobotParams()
    robot = SyntheticTDCR(params, range(4), seed=0)
    plans = col.session_plans(cfg, params)
    references = col.reference_poses(np.stack([p[0] for p in plans]), params, cfg)
    col.preposition(robot, home_config())
    slack = []
    col.track_references(robot, references, col.gain_schedule([p[1] for p in plans], references.shape[1] - 1),
                         np.stack([p[2] for p in plans]), cfg.rotation_weight_mm_per_rad,
                         on_step=lambda r: slack.append(int((~r.state.taut).sum())))
    assert 0.001 < sum(slack) / (len(slack) * 36) < 0.2


def test_true_robot_differs_from_nominal_but_not_wildly():
    p = RobotParams()
    true, nominal = p.true_geometry(), p.nominal_geometry()
    r_err = np.abs(np.asarray(true.tendon_radius_mm) / np.asarray(nominal.tendon_radius_mm) - 1)
    assert 0 < r_err.max() <= 0.08
    xi = torch.tensor([0.3, 0.2, -0.1, 0.3, 0.2, 0.1], dtype=torch.float64)
    d = (forward_kinematics(xi, true.lengths())[0] - forward_kinematics(xi, nominal.lengths())[0]).norm()
    assert 0.5 < d.item() < 30.0


def test_a_twist_turns_a_section_end_about_its_own_axis():
    """forward_kinematics' optional twist: turning the last section's end about its axis keeps the tip in place
    and turns its frame about its z axis; turning the first section's end moves the tip."""
    lengths = torch.tensor([200.0, 200.0, 200.0], dtype=torch.float64)
    xi = torch.tensor([0.1, 0.0, 0.0, 0.3, -0.4, 0.0], dtype=torch.float64)
    p, r = forward_kinematics(xi, lengths)
    p3, r3 = forward_kinematics(xi, lengths, torch.tensor([0.0, 0.0, 0.3], dtype=torch.float64))
    c, s_ = np.cos(0.3), np.sin(0.3)
    rz = torch.tensor([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    assert torch.allclose(p3, p, atol=1e-10) and torch.allclose(r3, r @ rz, atol=1e-12)
    p1, _ = forward_kinematics(xi, lengths, torch.tensor([0.3, 0.0, 0.0], dtype=torch.float64))
    assert (p1 - p).norm() > 5.0  # mm


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_runs_unchanged_on_cuda():
    acts = _random_actions(20, 2)
    cpu = _run(SyntheticTDCR(RobotParams(), [0, 1], seed=0), acts)
    gpu = _run(SyntheticTDCR(RobotParams(), [0, 1], seed=0, device="cuda"), acts.cuda())
    assert gpu.device.type == "cuda" and torch.isfinite(gpu).all()
    assert (cpu[:, :, :18] - gpu.cpu()[:, :, :18]).abs().max() < 1e-6  # motors do not depend on the noise stream


def test_a_restored_state_replays_bit_for_bit():
    acts = _random_actions(60, 2, seed=3)
    for seed in (7, [7, 9]):  # one generator for the batch, or one stream per robot
        robot = SyntheticTDCR(RobotParams(), [0, 1], seed=seed)
        _run(robot, acts[:25])
        saved = robot.state, robot.get_state()
        first = _run(robot, acts[25:])
        robot.set_state(saved[1])
        assert torch.equal(robot.state.play_mm, saved[0].play_mm) and torch.equal(robot.state.creep, saved[0].creep)
        assert torch.equal(_run(robot, acts[25:]), first)
    with pytest.raises(ValueError, match="a state of 2 robots"):
        SyntheticTDCR(RobotParams(), [0, 1, 2], seed=[1, 2, 3]).set_state(robot.get_state())


def test_copies_of_one_robot_see_exactly_what_it_sees():
    acts = _random_actions(50, 2, seed=4)
    robot = SyntheticTDCR(RobotParams(), [0, 3], seed=[2000, 11])
    _run(robot, acts[:20])
    twins = robot.replicate(1, 4)  # four copies of robot 1, mid-run
    ahead = _run(robot, acts[20:])
    copies = _run(twins, acts[20:, 1:2].expand(-1, 4, -1))
    for k in range(4):
        assert torch.equal(copies[:, k], ahead[:, 1])
    different = acts[20:, 1:2].expand(-1, 4, -1).clone()
    different[:, 2] *= -1  # one copy driven otherwise diverges; the others do not feel it
    other = _run(robot.replicate(0, 4), different)
    assert not torch.equal(other[:, 2], other[:, 0]) and torch.equal(other[:, 0], other[:, 1])
    with pytest.raises(ValueError, match="one seed per robot"):
        SyntheticTDCR(RobotParams(), [0], seed=1).replicate(0, 2)
