import numpy as np
import pytest
import torch

from tdcr_lite import path_ik, reference_files
from tdcr_lite import trajectories as T
from tdcr_lite.actions import MAX_MOTOR_SPEED_MM_S
from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, summarise, track, track_many
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.kinematics import forward_kinematics
from tdcr_lite.robot import RobotParams, SyntheticTDCR


@pytest.fixture(scope="module")
def line38():
    return T.letter("line", 38.0)


def test_letters_have_the_stated_size_speed_and_plane():
    origin, u, w = T.drawing_plane()
    for name in ("R", "O", "B", "T"):
        ref = T.letter(name, 23.0)
        local = (ref.poses[:, :3] - origin) @ np.stack([u, w], 1)
        height, width = np.ptp(local[:, 1]), np.ptp(local[:, 0])
        assert 110 <= height <= 125 and 60 <= width <= 100, (name, height, width)
        off_plane = (ref.poses[:, :3] - origin) @ np.cross(u, w)
        assert np.abs(off_plane).max() < 1e-9
        steps = np.linalg.norm(np.diff(ref.poses[:, :3], axis=0), axis=1)
        assert np.median(steps) == pytest.approx(0.46, rel=1e-3) and steps.max() <= 0.46 + 1e-9


def test_orientation_reference_is_reachable_on_the_nominal_model(line38):
    nominal = RobotParams().nominal_model()
    p, r = forward_kinematics(torch.as_tensor(line38.config), nominal.lengths_mm)
    assert np.linalg.norm(p.numpy() - line38.poses[:, :3], axis=1).max() < 1.0
    from tdcr_lite import so3

    assert torch.allclose(so3.log(r), torch.as_tensor(line38.poses[:, 3:]), atol=1e-9)


def test_user_reference_accepted_and_outside_rejected(tmp_path, line38):
    path = tmp_path / "ref.csv"
    ref = line38.poses[::4]  # 3 mm per step: as fast as the robot moves
    np.savetxt(path, ref, delimiter=",", header="x,y,z,rx,ry,rz", comments="")
    loaded = reference_files.load_reference(path)
    assert loaded.shape == (len(ref), 6)
    np.save(tmp_path / "ref.npy", ref)
    assert reference_files.load_reference(tmp_path / "ref.npy").shape == loaded.shape
    far = ref.copy()
    far[:, 2] += 300.0  # the whole line above the 600 mm robot
    with pytest.raises(ValueError, match=r"step 0 .* outside the reachable workspace"):
        reference_files.check_reference(far)
    jump = ref.copy()
    jump[5:, 0] += 50.0
    with pytest.raises(ValueError, match=r"step 5 moves the tip 5\d\.\d mm in one 20 ms step"):
        reference_files.check_reference(jump)
    with pytest.raises(ValueError, match=r"expected an array \(T, 6\)"):
        reference_files.check_reference(np.zeros((5, 3)))
    with pytest.raises(FileNotFoundError, match="reference file not found"):
        reference_files.load_reference(tmp_path / "none.csv")


def test_jacobian_matches_finite_differences_and_actions_are_constrained(line38):
    ctrl = JacobianController(JacobianConfig())
    l = ctrl.nominal.motors(torch.as_tensor(line38.config[0]))[None]
    j = ctrl.jacobian(l)[0]
    eps = 1e-6
    for k in range(9):
        d = torch.zeros(1, 9, dtype=torch.float64)
        d[0, k] = eps
        p1, r1 = ctrl.nominal.tip(l + d)
        p0, r0 = ctrl.nominal.tip(l - d)
        assert torch.allclose((p1 - p0)[0] / (2 * eps), j[:3, k], atol=1e-5)
        from tdcr_lite import so3

        w = so3.log(r1 @ r0.transpose(-1, -2))[0] / (2 * eps)
        assert torch.allclose(w, j[3:, k], atol=1e-6)
    obs = torch.zeros(1, 24, dtype=torch.float64)
    obs[0, :9] = l
    obs[0, 18:21] = torch.as_tensor(line38.poses[0, :3]) + 50.0
    a = ctrl.act(obs, torch.as_tensor(line38.poses), 0)
    assert a.abs().max() <= MAX_MOTOR_SPEED_MM_S + 1e-9
    assert torch.allclose(a.view(3, 3).sum(-1), torch.zeros(3, dtype=torch.float64), atol=1e-9)


def test_feedback_reduces_the_error_on_the_robot(line38):
    ff = track(JacobianController(JacobianConfig(mode="feedforward")), line38)
    hybrid = track(JacobianController(JacobianConfig(mode="hybrid", gain_per_s=3.0)), line38)
    assert hybrid.position_mm < ff.position_mm
    assert hybrid.steps == len(line38.poses) - 1 and hybrid.tip_mm.shape == (hybrid.steps, 3)
    s = summarise([ff, hybrid])
    assert set(s) == {38.0, "average"}
    w = np.array([ff.steps, hybrid.steps])
    assert s["average"]["position_mm"] == pytest.approx(np.average([ff.position_mm, hybrid.position_mm], weights=w))


def test_jacobian_sweep_picks_the_lowest_pose_cost_and_the_lowest_position_error_per_mode_and_per_speed():
    from tdcr_lite.jacobian import SpeedScheduledJacobian
    from tdcr_lite.paper.jacobian_sweep import jacobian_config, per_speed_configs, sweep_jacobian
    from tdcr_lite import tuning_paths

    paths, speeds = ("figure8", "square"), (38.0, 58.0)
    result = sweep_jacobian(gains=(1.0, 5.0), dampings=(0.3,), modes=("hybrid",), rotation_weights=(10.0, 300.0),
                            paths=paths, speeds=speeds)
    average = [r for r in result["rows"] if r["speed_mm_s"] == "average"]
    hybrid = [r for r in average if r["mode"] == "hybrid"]
    assert len(hybrid) == 4 and len(average) == 6 and len(result["rows"]) == 6 * 3
    assert result["criterion"] == "pose_cost"
    assert result["best"]["hybrid"]["pose_cost"] == min(r["pose_cost"] for r in hybrid)
    assert result["best_position"]["hybrid"]["position_mm"] == min(r["position_mm"] for r in hybrid)
    assert len({r["pose_cost"] for r in hybrid}) == 4  # the rotation weight changes the runs
    for v in speeds:  # per speed: the best of every mode and setting at that speed
        at_v = [r for r in result["rows"] if r["speed_mm_s"] == v]
        assert result["best_per_speed"][str(v)]["pose_cost"] == min(r["pose_cost"] for r in at_v)
        assert result["best_position_per_speed"][str(v)]["position_mm"] == min(r["position_mm"] for r in at_v)
    best = result["best"]["hybrid"]
    assert [r["rotation_weight_mm_per_rad"] for r in result["rotation_weight_sensitivity"]["hybrid"]] == [10.0, 300.0]
    assert jacobian_config(best).rotation_weight_mm_per_rad == best["rotation_weight_mm_per_rad"]
    with pytest.raises(KeyError):  # a row names all its settings
        jacobian_config({"mode": "hybrid", "gain_per_s": 1.0, "damping": 0.3})
    assert result["tuning"] == {"paths": list(paths), "speeds_mm_s": list(speeds)}
    # the controller tuned per speed reruns each speed's best row: its own settings on each reference
    refs = [tuning_paths.reference(n, v) for v in speeds for n in paths]
    runs = track_many(SpeedScheduledJacobian(per_speed_configs(result["best_position_per_speed"])), refs)
    for v, s in summarise(runs).items():
        if v != "average":
            assert s["position_mm"] == pytest.approx(result["best_position_per_speed"][str(v)]["position_mm"],
                                                     rel=0, abs=REPEAT_TOLERANCE_MM)  # a batch of other size


def test_a_jacobian_tuned_per_speed_takes_each_references_settings_and_refuses_a_speed_it_lacks():
    from tdcr_lite.jacobian import JacobianConfig, SpeedScheduledJacobian

    slow, fast = JacobianConfig(gain_per_s=2.0), JacobianConfig(gain_per_s=20.0, damping=0.1)
    refs = [T.letter("line", 58.0), T.letter("line", 23.0)]
    scheduled = SpeedScheduledJacobian({23.0: slow, 58.0: fast})
    with pytest.raises(RuntimeError, match="track_many"):  # not told its references yet
        scheduled.act(torch.zeros(1, 24, dtype=torch.float64), torch.as_tensor(refs[0].poses), 0)
    alone = [track(JacobianController(c), r) for c, r in ((fast, refs[0]), (slow, refs[1]))]
    together = track_many(scheduled, refs)
    for a, b in zip(alone, together):
        assert b.position_mm == pytest.approx(a.position_mm, rel=0, abs=REPEAT_TOLERANCE_MM)
    assert abs(track(JacobianController(slow), refs[0]).position_mm - together[0].position_mm) > 0.1  # not one setting
    with pytest.raises(ValueError, match=r"no settings for speed\(s\) \[38.0\] mm/s"):
        track_many(scheduled, [T.letter("line", 38.0)])
    with pytest.raises(ValueError, match="configs_by_speed"):
        SpeedScheduledJacobian({})


def test_letters_are_reachable_by_the_true_robot_but_not_by_a_twisted_one():
    """The references are made on the nominal model; the shipped true robot can reach them (so a tracking error
    is the controller's); a robot whose sections twist with the bend beyond them cannot, in position and
    orientation together."""
    poses = T.letter("O", 38.0).poses[::60]
    pos, ori = path_ik.true_reach_error(poses)
    assert pos.mean() < 2.0 and ori.mean() < 1.0
    twisted = RobotParams(section_torsion_per_rad=0.2)
    _, ori_twisted = path_ik.true_reach_error(poses, twisted)
    assert ori_twisted.mean() > 3.0
    xi = torch.tensor([[0.3, 0.1, 0.4, -0.2, 0.5, 0.2]], dtype=torch.float64)  # the twist is the one documented
    theta = xi.reshape(3, 2).norm(dim=-1)
    lengths = twisted.true_geometry().lengths()
    p, r = path_ik.true_robot_kinematics(twisted)(xi)
    p0, r0 = forward_kinematics(xi, lengths, 0.2 * torch.stack([theta[1] + theta[2], theta[2], 0 * theta[0]]))
    assert torch.allclose(p, p0, atol=1e-12) and torch.allclose(r, r0, atol=1e-12)
    robot = SyntheticTDCR(twisted, [0], 0)  # the robot's own tip turns with it
    robot.xi = xi.to(robot.xi.dtype)
    robot_p, robot_r = robot.true_tip()
    assert torch.allclose(robot_p.double(), p0, atol=1e-4) and torch.allclose(robot_r.double(), r0, atol=1e-6)
    assert not torch.allclose(robot_r.double(), forward_kinematics(xi, lengths)[1], atol=1e-3)


def test_setpoint_step_holds_steps_and_stands_still():
    ref = T.setpoint_step(step_mm=(15.0, 0.0, 0.0), step_at_s=1.0, duration_s=10.0)
    assert ref.poses.shape == (500, 6) and ref.config.shape == (500, 6)
    moved = np.linalg.norm(ref.poses[:, :3] - ref.poses[0, :3], axis=1)
    assert np.all(moved[:50] == 0) and np.allclose(moved[50:], 15.0)
    assert np.allclose(ref.poses[0, :3], T.letter("O", 23.0).poses[0, :3])
    with pytest.raises(ValueError, match="step_mm"):
        T.setpoint_step(step_mm=(1.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="step_at_s"):
        T.setpoint_step(step_at_s=12.0, duration_s=10.0)


def test_setpoint_hold_refuses_a_moving_reference(line38):
    from tdcr_lite.paper.setpoint import setpoint_hold

    with pytest.raises(ValueError, match="stand still"):
        setpoint_hold(JacobianController(), line38)


def test_jacobian_oscillates_by_itself_once_the_gain_is_raised():
    """docs/robot.md, calibration targets: the baseline holds a setpoint at a low gain and keeps the tip moving at a high
    one, with the reference standing still (measured: K = 2 /s 3.6 mm / 1.4 mm/s, K = 20 /s 17.7 mm / 26.6 mm/s)."""
    from tdcr_lite.paper.setpoint import oscillation_sweep

    low, high = oscillation_sweep(gains=(2.0, 20.0), modes=(("feedback", 0.3, 100.0),))
    assert low["tail_peak_to_peak_mm"] < 6.0 and low["tail_speed_rms_mm_s"] < 3.0
    assert high["tail_peak_to_peak_mm"] > 10.0 and high["tail_speed_rms_mm_s"] > 5 * low["tail_speed_rms_mm_s"]


def test_a_back_and_forth_between_two_reachable_points_is_accepted():
    """Reversals are no reason to refuse a path: the IK reaches every point of a segment drawn there and back."""
    o = T.letter("O", 38.0).poses
    a, b = o[0], o[len(o) // 2]  # 120 mm apart
    seg = np.linspace(a, b, int(np.ceil(np.linalg.norm(b[:3] - a[:3]) / 2.0)))  # 2 mm per step
    back_and_forth = np.concatenate([seg, seg[::-1], seg])
    assert reference_files.check_reference(back_and_forth).shape == back_and_forth.shape
