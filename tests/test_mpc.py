"""The planner through the learned surrogate: deployable (it reads only o_t and its own a_{t-1}) and working."""
import pytest
import torch

from tdcr_lite import trajectories
from tdcr_lite.bptt import CostWeights
from tdcr_lite.evaluation import track
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from studies.mpc import MPPIConfig, SurrogateMPCController, refine
from tdcr_lite.paper.training import shipped_surrogate

SMALL = MPPIConfig(samples=16, weights=CostWeights(action=0.0, motion=1e-3))


@pytest.fixture(scope="module")
def short():
    ref = trajectories.letter("O", 38.0)
    return trajectories.Reference("O[:80]", 38.0, ref.poses[:80], ref.config[:80])


def test_the_surrogate_mpc_tracks_far_better_than_feedforward_and_than_standing_still(short):
    mpc = track(SurrogateMPCController(shipped_surrogate(), SMALL), short, settle_s=1.0)
    feedforward = track(JacobianController(JacobianConfig("feedforward", 0.0, 0.1)), short, settle_s=1.0)

    class Still:
        def reset(self):
            pass

        def act(self, obs, reference, t):
            return torch.zeros(obs.shape[0], 9, dtype=obs.dtype)

    still = track(Still(), short, settle_s=1.0)
    assert mpc.position_mm < 0.5 * feedforward.position_mm and mpc.position_mm < 0.5 * still.position_mm


def test_the_surrogate_mpc_needs_no_robot_and_is_not_privileged(short):
    mpc = SurrogateMPCController(shipped_surrogate(), MPPIConfig(samples=4, horizon_steps=5))
    assert not getattr(mpc, "privileged", False)
    obs = torch.zeros(2, 24)
    a = mpc.act(obs, torch.as_tensor(short.poses), 0)
    assert a.shape == (2, 9) and mpc.model_steps == 2 * 4 * 5


def test_refine_weights_the_cheapest_sequence_most():
    cfg = MPPIConfig(samples=3, horizon_steps=2, temperature=0.1)
    seqs = torch.stack([torch.full((2, 9), v) for v in (0.0, 1.0, 2.0)])  # (B K = 3, H, 9)
    plan = refine(seqs, torch.tensor([5.0, 0.0, 10.0]), cfg)
    assert plan.shape == (1, 2, 9) and abs(plan[0, 0, 0].item() - 1.0) < 0.01
