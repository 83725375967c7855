"""The Jacobian baseline of eq. (4): weighted damped least squares on the nominal model.

    a_t = J^+(l_t) (v_ff + K e_t),    J^+ = (J^T W J + mu^2 I)^-1 J^T W

J (6 x 9) is the Jacobian of the nominal tip twist with respect to the motor lengths, J = J_xi(pinv(A) l) pinv(A)
(`kinematics.pose_jacobian`: the PCC kinematics differentiated analytically; the angular rows from dR R^T). The
pose error is e = [p* - p; Log(R* R^T)] (world frame), the feedforward the reference's own velocity v_ff = [(p*_{t+1} - p*_t)/dt; Log(R*_{t+1} R*_t^T)/dt],
W = diag(1, 1, 1, w_R^2, w_R^2, w_R^2) (rotation errors scaled by w_R, mm/rad, before squaring), and mu^2 = damping^2 * trace(J^T W J)/9 (damping relative to
the Jacobian's scale, so one value works across the workspace). Variants as in the authors' table:
'feedforward' (v_ff only), 'feedback' (K e only), 'hybrid' (both; the paper's "Jacobian-based" row). The output
goes through the same action constraint as every controller.

One controller steps a batch of robots (`evaluation.track_many`): each row follows its own reference, and with a
sequence of configurations row b uses configs[b] (a gain and damping sweep in one batch).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from . import so3
from .actions import constrain_action
from .kinematics import pose_jacobian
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
    """act(obs (B, 24), reference (B, T, 6) or (T, 6), t) -> motor velocities (B, 9) mm/s, tracking reference[:, t]
    next. `command(obs, ref_now, ref_next)` is the batched law itself.

    config: one JacobianConfig for every row, or a sequence of them, one per row of the batch it will step."""

    def __init__(self, config=JacobianConfig(), params: RobotParams = RobotParams()):
        self.params = params
        self.nominal = params.nominal_model()
        self._configure(config)

    def _configure(self, config) -> None:
        """Set the per-row settings from one JacobianConfig or a sequence of them."""
        configs = (config,) if isinstance(config, JacobianConfig) else tuple(config)
        if not configs or not all(isinstance(c, JacobianConfig) for c in configs):
            raise ValueError(f"JacobianController: config must be a JacobianConfig or a non-empty sequence of them, "
                             f"got {config!r}")
        self.configs = configs
        self.config = configs[0] if len(configs) == 1 else None
        f64 = dict(dtype=torch.float64)
        # per row: v = c_ff v_ff + K_eff e with (c_ff, K_eff) = (1, 0) feedforward, (0, K) feedback, (1, K) hybrid
        self._ff = torch.tensor([0.0 if c.mode == "feedback" else 1.0 for c in configs], **f64)[:, None]
        self._gain = torch.tensor([0.0 if c.mode == "feedforward" else c.gain_per_s for c in configs], **f64)[:, None]
        self._damping2 = torch.tensor([c.damping**2 for c in configs], **f64)
        self._w = torch.tensor([[1.0, 1.0, 1.0] + [c.rotation_weight_mm_per_rad**2] * 3 for c in configs], **f64)

    def jacobian(self, motor_mm: torch.Tensor) -> torch.Tensor:
        """J (B, 6, 9): [dp/dl; omega/dl] at the measured motor lengths (B, 9) mm."""
        pinv = self.nominal.tendon_pinv  # (6, 9): xi = pinv l
        _, r, jp, jr = pose_jacobian(motor_mm.double() @ pinv.T, self.nominal.lengths_mm)
        jp, jr = jp @ pinv, jr @ pinv  # (B, 3, 9), (B, 3, 3, 9): the chain rule through xi
        omega = torch.einsum("bijk,blj->bilk", jr, r)  # dR R^T, skew in (i, l)
        jw = torch.stack([omega[:, 2, 1], omega[:, 0, 2], omega[:, 1, 0]], 1)
        return torch.cat([jp, jw], 1)

    def reset(self) -> None:
        """No internal state: eq. (4) is memoryless."""

    def keep_first(self, n: int) -> None:
        """The batch keeps its first n rows (`evaluation.track_many` drops ended runs): so do the configurations."""
        if len(self.configs) > 1:
            self.configs = self.configs[:n]
            self._ff, self._gain, self._damping2, self._w = (x[:n] for x in (self._ff, self._gain, self._damping2, self._w))

    def act(self, obs: torch.Tensor, reference: torch.Tensor, t: int) -> torch.Tensor:
        ref = reference if reference.ndim == 3 else reference[None]
        nxt = min(t + 1, ref.shape[1] - 1)
        batch = obs.shape[0]
        return self.command(obs, ref[:, t].expand(batch, 6), ref[:, nxt].expand(batch, 6))

    def command(self, obs: torch.Tensor, ref_now: torch.Tensor, ref_next: torch.Tensor) -> torch.Tensor:
        """Eq. (4) for a batch with the configured settings: obs (B, 24), ref_now (B, 6), ref_next (B, 6) -> (B, 9)
        mm/s."""
        if len(self.configs) not in (1, obs.shape[0]):
            raise ValueError(f"JacobianController: {len(self.configs)} configurations for a batch of {obs.shape[0]}")
        return self.law(obs, ref_now, ref_next, self._ff, self._gain, self._damping2)

    def law(self, obs, ref_now, ref_next, feedforward, gain_per_s, damping2) -> torch.Tensor:
        """Eq. (4) with explicit per-row settings: feedforward coefficient (B, 1), gain (B, 1) 1/s, squared relative
        damping (B,) (data collection draws them per piece). -> (B, 9) mm/s, constrained."""
        dt = self.params.dt_s
        obs, ref_now, ref_next = obs.double(), ref_now.double(), ref_next.double()
        pose = obs[:, POSE_SLICE]
        r_meas, r_now, r_next = so3.exp(pose[:, 3:]), so3.exp(ref_now[:, 3:]), so3.exp(ref_next[:, 3:])
        error = torch.cat([ref_now[:, :3] - pose[:, :3], so3.log(r_now @ r_meas.transpose(-1, -2))], -1)
        v_ff = torch.cat([(ref_next[:, :3] - ref_now[:, :3]) / dt, so3.log(r_next @ r_now.transpose(-1, -2)) / dt], -1)
        v = feedforward * v_ff + gain_per_s * error  # eq. (4): v_ff + K e, or one of them
        a = damped_least_squares(self.jacobian(obs[:, :9]), v, self._w, damping2)
        return constrain_action(a, self.params.max_motor_speed_mm_s)


def damped_least_squares(j: torch.Tensor, v: torch.Tensor, w: torch.Tensor, damping2: torch.Tensor) -> torch.Tensor:
    """The solve of eq. (4): (J^T W J + mu^2 I)^-1 J^T W v with mu^2 = damping^2 trace(J^T W J) / 9.
    j (B, 6, 9), v (B, 6), w (B, 6) or (6,) the diagonal of W, damping2 (B,) or a float -> (B, 9) mm/s."""
    jtw = j.transpose(-1, -2) * (w if w.ndim == 2 else w[None])[:, None, :]  # (B, 9, 6)
    jtwj = jtw @ j
    mu2 = torch.as_tensor(damping2, dtype=j.dtype) * jtwj.diagonal(dim1=-2, dim2=-1).sum(-1) / 9
    eye = torch.eye(j.shape[-1], dtype=j.dtype, device=j.device)
    return torch.linalg.solve(jtwj + mu2[:, None, None] * eye, jtw @ v[..., None])[..., 0]


class SpeedScheduledJacobian(JacobianController):
    """The Jacobian baseline with its settings chosen per reference speed, as a sweep at each speed picks them:
    configs_by_speed {tip speed mm/s: JacobianConfig}. Evaluation tells it the references it runs (`prepare`, which
    `evaluation.track_many` calls before the first step): row b takes the settings of reference b's speed."""

    def __init__(self, configs_by_speed: dict, params: RobotParams = RobotParams()):
        by_speed = {float(v): c for v, c in dict(configs_by_speed).items()}
        if not by_speed or not all(isinstance(c, JacobianConfig) for c in by_speed.values()):
            raise ValueError(f"SpeedScheduledJacobian: configs_by_speed must map speeds (mm/s) to JacobianConfigs, "
                             f"got {configs_by_speed!r}")
        self.by_speed = by_speed
        super().__init__(next(iter(by_speed.values())), params)
        self._prepared = False

    def prepare(self, references: list) -> None:
        """One row per reference, each with the settings of its speed (`Reference.speed_mm_s`)."""
        speeds = [float(r.speed_mm_s) for r in references]
        missing = sorted(set(speeds) - set(self.by_speed))
        if missing:
            raise ValueError(f"SpeedScheduledJacobian: no settings for speed(s) {missing} mm/s; it has "
                             f"{sorted(self.by_speed)}")
        self._configure([self.by_speed[v] for v in speeds])
        self._prepared = True

    def command(self, obs, ref_now, ref_next):
        if not self._prepared:
            raise RuntimeError("SpeedScheduledJacobian: its settings depend on the references' speeds; run it through "
                               "evaluation.track_many, which calls prepare(references)")
        return super().command(obs, ref_now, ref_next)

