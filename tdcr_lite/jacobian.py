"""The Jacobian baseline of eq. (4): weighted damped least squares on the nominal model.

    a_t = J^+(l_t) (v_ff + K e_t),    J^+ = (J^T W J + mu^2 I)^-1 J^T W

J (6 x 9) is the Jacobian of the nominal tip twist with respect to the motor lengths, J = J_xi(pinv(A) l) pinv(A)
(autograd of the PCC kinematics; the angular rows from dR R^T). The pose error is e = [p* - p; Log(R* R^T)]
(world frame), the feedforward the reference's own velocity v_ff = [(p*_{t+1} - p*_t)/dt; Log(R*_{t+1} R*_t^T)/dt],
W = diag(1, 1, 1, w_R^2, w_R^2, w_R^2) (rotation errors scaled by w_R, mm/rad, before squaring), and mu^2 = damping^2 * trace(J^T W J)/9 (damping relative to
the Jacobian's scale, so one value works across the workspace). Variants as in the authors' table:
'feedforward' (v_ff only), 'feedback' (K e only), 'hybrid' (both; the paper's "Jacobian-based" row). The output
goes through the same action constraint as every controller.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.func import jacrev

from . import so3
from .actions import constrain_action
from .kinematics import forward_kinematics
from .robot import POSE_SLICE, RobotParams

MODES = ("feedforward", "feedback", "hybrid")


@dataclass(frozen=True)
class JacobianConfig:
    mode: str = "hybrid"
    gain_per_s: float = 3.0  # K, 1/s
    damping: float = 0.3  # relative damping of the least squares
    rotation_weight_mm_per_rad: float = 100.0  # w_R

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"JacobianConfig.mode: expected one of {MODES}, got {self.mode!r}")
        if self.gain_per_s < 0 or self.damping < 0 or self.rotation_weight_mm_per_rad < 0:
            raise ValueError("JacobianConfig: gain, damping and rotation weight must be >= 0")


class JacobianController:
    """act(obs (1, 24), reference (T, 6), t) -> motor velocities (1, 9) mm/s, tracking reference[t] next.
    `command(obs, ref_now, ref_next)` is the batched law itself."""

    def __init__(self, config: JacobianConfig = JacobianConfig(), params: RobotParams = RobotParams()):
        self.config, self.params = config, params
        self.nominal = params.nominal_model()
        pinv, lengths = self.nominal.tendon_pinv, self.nominal.lengths_mm

        def pose_parts(l):
            p, r = forward_kinematics(l @ pinv.T, lengths)
            return (p, r), r  # differentiate p and R; also return R itself

        self._jac = jacrev(pose_parts, has_aux=True)

    def jacobian(self, motor_mm: torch.Tensor) -> torch.Tensor:
        """J (B, 6, 9): [dp/dl; omega/dl] at the measured motor lengths (B, 9) mm."""
        rows = []
        for l in motor_mm.double():
            (jp, jr), r = self._jac(l)  # (3, 9), (3, 3, 9), R (3, 3)
            omega = torch.einsum("ijk,lj->ilk", jr, r)  # dR R^T, skew in (i, l)
            jw = torch.stack([omega[2, 1], omega[0, 2], omega[1, 0]])
            rows.append(torch.cat([jp, jw]))
        return torch.stack(rows)

    def reset(self) -> None:
        """No internal state: eq. (4) is memoryless."""

    def act(self, obs: torch.Tensor, reference: torch.Tensor, t: int) -> torch.Tensor:
        nxt = min(t + 1, len(reference) - 1)
        return self.command(obs, reference[t:t + 1], reference[nxt:nxt + 1])

    def command(self, obs: torch.Tensor, ref_now: torch.Tensor, ref_next: torch.Tensor) -> torch.Tensor:
        """Eq. (4) for a batch: obs (B, 24), ref_now (B, 6), ref_next (B, 6) -> (B, 9) mm/s."""
        cfg, dt = self.config, self.params.dt_s
        obs, ref_now, ref_next = obs.double(), ref_now.double(), ref_next.double()
        pose = obs[:, POSE_SLICE]
        r_meas, r_now, r_next = so3.exp(pose[:, 3:]), so3.exp(ref_now[:, 3:]), so3.exp(ref_next[:, 3:])
        error = torch.cat([ref_now[:, :3] - pose[:, :3], so3.log(r_now @ r_meas.transpose(-1, -2))], -1)
        v_ff = torch.cat([(ref_next[:, :3] - ref_now[:, :3]) / dt, so3.log(r_next @ r_now.transpose(-1, -2)) / dt], -1)
        v = {"feedforward": v_ff, "feedback": cfg.gain_per_s * error, "hybrid": v_ff + cfg.gain_per_s * error}[cfg.mode]
        j = self.jacobian(obs[:, :9])
        w = torch.tensor([1.0, 1.0, 1.0] + [cfg.rotation_weight_mm_per_rad**2] * 3, dtype=torch.float64)
        jtw = j.transpose(-1, -2) * w  # (B, 9, 6)
        jtwj = jtw @ j
        mu2 = cfg.damping**2 * jtwj.diagonal(dim1=-2, dim2=-1).sum(-1) / 9
        a = torch.linalg.solve(jtwj + mu2[:, None, None] * torch.eye(9, dtype=torch.float64), (jtw @ v[..., None]))
        return constrain_action(a.squeeze(-1), self.params.max_motor_speed_mm_s)
