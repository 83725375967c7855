"""The start of every evaluation run: the same pre-positioning and hold for every controller, the reaching error,
the settling time and the offset start."""
import numpy as np
import pytest
import torch

from tdcr_lite import trajectories
from tdcr_lite.evaluation import HOLD_S, track_many
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.paper import start


class Recorder:
    """Wraps a controller; records the observation of its first call and how many calls hold the first point."""

    def __init__(self, inner):
        self.inner, self.first_obs, self.hold_calls, self.holding = inner, None, 0, True

    def reset(self):
        self.inner.reset()

    def act(self, obs, reference, t):
        if self.first_obs is None:
            self.first_obs = obs.clone()
        same_point = bool((reference[:, -1] == reference[:, 0]).all())  # the hold's reference stands still
        self.holding = self.holding and same_point
        self.hold_calls += self.holding
        return self.inner.act(obs, reference, t)


def test_every_controller_starts_from_the_same_state_and_holds_as_long():
    ref = trajectories.letter("line", 58.0)
    a, b = (Recorder(JacobianController(JacobianConfig(mode, 5.0, 0.3))) for mode in ("feedback", "feedforward"))
    runs = [track_many(c, [ref], settle_s=1.0)[0] for c in (a, b)]
    assert torch.equal(a.first_obs, b.first_obs)  # the pre-positioning does not depend on the controller
    assert a.hold_calls == b.hold_calls == int(round(1.0 / 0.02))
    assert runs[0].reach_position_mm < runs[1].reach_position_mm  # feedforward never corrects the IK's miss
    assert np.isfinite([runs[0].reach_position_mm, runs[0].reach_orientation_deg, runs[0].pose_cost]).all()
    assert HOLD_S >= 5.0


def test_settling_time_and_the_offset_reference():
    dt = 0.02
    profile = np.concatenate([np.linspace(50, 2, 100), np.full(300, 2.0)])
    assert start.settling_time(profile, dt) == pytest.approx(97 * dt)  # the last step more than 1 mm above 2 mm
    assert start.settling_time(np.full(100, 3.0), dt) == 0.0
    ref = trajectories.letter("O", 23.0)
    off = start.started_off(ref, 20.0)
    assert len(off.poses) == len(ref.poses) + 1 and np.array_equal(off.poses[1:], ref.poses)
    assert np.linalg.norm(off.poses[0, :3] - ref.poses[0, :3]) == pytest.approx(20.0)
    assert np.array_equal(off.poses[0, 3:], ref.poses[0, 3:])
    held = start.held(ref, 2.0, dt)
    assert len(held.poses) == 101 and (held.poses == ref.poses[0]).all()


def test_a_feedback_controller_settles_and_recovers_from_an_offset():
    refs = [trajectories.letter("line", 23.0)]
    ctrl = JacobianController(JacobianConfig("feedback", 10.0, 0.3))
    profile = start.hold_profile(ctrl, refs, seconds=4.0)
    assert profile[-1] < 0.5 * profile[0]  # it reaches towards the first pose
    assert start.offset_recovery(ctrl, refs)[0] < 25.0  # mm over the first 2 s after a 20 mm offset
