"""How far ahead does a model predict the robot? Baselines and the error-versus-horizon evaluation.

Every predictor has one method, the interface of `Surrogate.predict`:

    predict(obs_hist (B, W, 24), actions (B, W - 1 + H, 9)) -> predicted o_{s+W} .. o_{s+W+H-1}, (B, H, 24)

given the real observations o_s .. o_{s+W-1} and the logged actions a_s .. a_{s+W+H-2}. Predictions are fully
auto-regressive: after the last real observation nothing but the actions is known.

Baselines:
- `ZeroOrderHold`: the robot stays where it was last seen.
- `NominalKinematics`: the ideal robot driven by the commanded velocities (motor integration with the speed and
  position limits, nominal PCC kinematics), anchored at the last measured pose: p_k = p_0 + FK(l_k) - FK(l_0),
  R_k = R_nom(l_k) R_nom(l_0)^T R_0. No hysteresis, lag or drift.
- the memoryless MLP: `Surrogate` with `SurrogateConfig(kind="mlp")`, trained exactly like the recurrent one.
"""
from __future__ import annotations

import numpy as np
import torch

from . import so3
from .actions import constrain_action
from .data import Dataset, window_starts
from .kinematics import TENDONS_PER_SECTION
from .robot import OBS_SLICES, RobotParams
from .runtime import EVAL_DTYPE, for_evaluation

POS, ROT, MOTOR = OBS_SLICES["position_mm"], OBS_SLICES["rotvec_rad"], OBS_SLICES["motor_mm"]


class ZeroOrderHold:
    name = "zero-order hold"

    def predict(self, obs_hist: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        horizon = actions.shape[1] - obs_hist.shape[1] + 1
        return obs_hist[:, -1:].expand(-1, horizon, -1)


class NominalKinematics:
    name = "nominal kinematics"

    def __init__(self, params: RobotParams = RobotParams()):
        self.params = params
        self.model = params.nominal_model()
        self.limits = torch.tensor(np.repeat(params.motor_limits_mm, TENDONS_PER_SECTION), dtype=torch.float64)

    def predict(self, obs_hist: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        dtype, device = obs_hist.dtype, obs_hist.device
        o0 = obs_hist[:, -1].double().cpu()
        future = actions[:, obs_hist.shape[1] - 1:].double().cpu()
        vmax = self.params.max_motor_speed_mm_s
        velocity = constrain_action(future, vmax).clamp(-vmax, vmax)
        motors = []
        motor = o0[:, MOTOR]
        for k in range(velocity.shape[1]):  # integrate with the position limits, as the motors do
            motor = torch.minimum(torch.maximum(motor + velocity[:, k] * self.params.dt_s, -self.limits), self.limits)
            motors.append(motor)
        motors = torch.stack(motors, 1)
        p0, r0 = self.model.tip(o0[:, MOTOR])
        pk, rk = self.model.tip(motors)
        position = o0[:, None, POS] + pk - p0[:, None]
        rotation = rk @ r0.transpose(-1, -2)[:, None] @ so3.exp(o0[:, ROT])[:, None]
        pred = torch.cat([motors, velocity, position, so3.log(rotation)], -1)
        return pred.to(dtype=dtype, device=device)


def _gather(array: np.ndarray, starts: np.ndarray, length: int, device) -> torch.Tensor:
    idx = starts[:, None] + np.arange(length)
    return torch.as_tensor(array[idx], dtype=EVAL_DTYPE, device=device)


def _evaluated(predictor):
    """A learned predictor as a float64 copy (`runtime.for_evaluation`); the others compute in float64 already."""
    return for_evaluation(predictor) if isinstance(predictor, torch.nn.Module) else predictor


def pose_errors(pred: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Position error (mm) and geodesic orientation error (deg) between poses (..., 6) or observations (..., 24)."""
    if pred.shape[-1] == 24:
        pred, target = pred[..., 18:24], target[..., 18:24]
    pos = (pred[..., :3] - target[..., :3]).norm(dim=-1)
    rot = torch.rad2deg(so3.geodesic_angle(so3.exp(pred[..., 3:].double()), so3.exp(target[..., 3:].double())))
    return pos, rot


@torch.no_grad()
def horizon_errors(predictor, dataset: Dataset, sessions, warmup: int = 50, horizon: int = 250,
                   n_windows: int = 256, batch: int = 128, device="cpu") -> dict:
    """Mean position (mm) and orientation (deg) error of auto-regressive predictions, per horizon 1..H.

    Windows start at n_windows evenly spaced rows of the given sessions (deterministic); the targets are the
    measured observations the models are trained to predict.
    """
    length = warmup + horizon
    starts = window_starts(dataset, sessions, length)
    starts = starts[np.linspace(0, len(starts) - 1, min(n_windows, len(starts))).astype(int)]
    predictor = _evaluated(predictor)
    pos_sum = torch.zeros(horizon, dtype=torch.float64)
    rot_sum = torch.zeros(horizon, dtype=torch.float64)
    for i in range(0, len(starts), batch):
        s = starts[i:i + batch]
        obs = _gather(dataset.obs, s, length, device)
        act = _gather(dataset.action, s, length - 1, device)
        pred = predictor.predict(obs[:, :warmup], act)
        pos, rot = pose_errors(pred, obs[:, warmup:])
        pos_sum += pos.double().sum(0).cpu()
        rot_sum += rot.double().sum(0).cpu()
    n = len(starts)
    return {"horizon_steps": list(range(1, horizon + 1)), "position_mm": (pos_sum / n).tolist(),
            "orientation_deg": (rot_sum / n).tolist(), "windows": n, "warmup_steps": warmup}


@torch.no_grad()
def free_run(predictor, obs: np.ndarray, actions: np.ndarray, true_pose: np.ndarray, warmup: int = 50,
             device="cpu") -> dict:
    """Predict a whole trajectory from its first `warmup` observations and all actions.

    obs (T, 24), actions (T, 9), true_pose (T, 6) of one robot run. Returns the predicted poses (T - warmup, 6)
    and their errors against the robot's true (noise-free) poses.
    """
    o = torch.as_tensor(obs[None, :warmup], dtype=EVAL_DTYPE, device=device)
    a = torch.as_tensor(actions[None, :-1], dtype=EVAL_DTYPE, device=device)
    pred = _evaluated(predictor).predict(o, a)[0, :, 18:24].cpu()
    truth = torch.as_tensor(true_pose[warmup:])
    pos, rot = pose_errors(pred, truth)
    return {"pred_pose": pred.numpy(), "true_pose": truth.numpy(), "position_mm": pos.numpy(), "orientation_deg": rot.numpy()}
