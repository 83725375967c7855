"""An oracle: model predictive control through exact copies of the true robot. Privileged, never deployable.

No real controller can do this: at every control step it copies the robot's full hidden state (hysteresis, slack,
backbone modes, stick state, drift, the sensor's latency buffer, the noise to come) into K planning robots, tries K
action sequences of H steps on them, and applies the first action of the refined plan. Its error is a floor for
this robot: what its motor speed limit, lag, play and latency allow, against which a learned controller's error is
measured (how much of the achievable accuracy it reaches).

The planner is MPPI (model predictive path integral): sample K sequences around the current plan U (B, H, 9),
U_k = U + sigma eps_k with eps_k smooth in time (a straight line between two random knots at the plan's start and
end: white noise per step would be all jitter), the first one U itself, through the action constraint; score each
with the pose part of the policies' eq. (9) on the copies' true poses, J_k = sum_i w_p |p_i - p*_i|^2 +
w_R d(R_i, R*_i)^2 (alpha |Delta a|^2 too if weights.action > 0); weight them w_k = softmax(-(J_k - min J) /
(temperature x (max J - min J))), the temperature relative to the spread of the costs; U <- sum_k w_k U_k,
repeated `iterations` times; apply U[0]; shift the plan by one step to warm-start the next. Every control step costs
K x H x iterations robot steps.

It acts on the true state, so it refuses to act until `evaluation.track_many` has attached the robot it controls.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from .actions import constrain_action
from .bptt import CostWeights, step_cost
from .robot import SyntheticTDCR


@dataclass(frozen=True)
class OracleConfig:
    horizon_steps: int = 50  # H, steps planned ahead (1 s: longer than the robot's lag, or actions show no effect)
    samples: int = 32  # K, action sequences tried per step
    iterations: int = 1  # MPPI refinements per step
    noise_mm_s: float = 6.0  # sigma of the sampled action perturbations, mm/s
    temperature: float = 0.1  # of the softmax over the sequences' costs, relative to their spread
    weights: CostWeights = CostWeights(action=0.0)  # eq. (9)'s pose terms, the shipped policies' weights
    seed: int = 0  # of the sampled perturbations

    def __post_init__(self):
        if min(self.horizon_steps, self.samples, self.iterations) < 1 or self.noise_mm_s < 0 or self.temperature <= 0:
            raise ValueError("OracleConfig: horizon_steps, samples, iterations >= 1, noise_mm_s >= 0 and "
                             "temperature > 0 required")


class OracleController:
    """act(obs (B, 24), reference (B, T, 6), t) -> (B, 9) mm/s, planned through copies of the attached robot.
    `robot_steps` counts the planning robot-steps taken (K x H x iterations per robot and control step)."""

    privileged = True  # reads the true robot's hidden state: a floor, never a deployable controller

    def __init__(self, config: OracleConfig = OracleConfig()):
        self.config = config
        self.robot = None
        self.reset()

    def attach(self, robot: SyntheticTDCR) -> None:
        """Plan through copies of this robot (`evaluation.track_many` attaches the robot it runs)."""
        if robot._robot_seeds is None:
            raise ValueError("OracleController: needs a robot with one seed per robot, whose copies see its noise")
        cfg, batch = self.config, robot.batch_size
        self.robot = robot
        rows = [b for b in range(batch) for _ in range(cfg.samples)]
        self.planner = SyntheticTDCR(robot.params, robot.sessions.session_ids[rows], [robot._robot_seeds[b] for b in rows],
                                     dtype=robot.dtype, device=robot.device)
        self.generator = torch.Generator(device=robot.device).manual_seed(cfg.seed)

    def reset(self) -> None:
        self.plan, self.prev, self.robot_steps = None, None, 0

    def keep_first(self, n: int) -> None:
        """The batch keeps its first n robots: so do the plans and the planning copies."""
        self.plan = None if self.plan is None else self.plan[:n]
        self.prev = None if self.prev is None else self.prev[:n]
        self.planner.keep_first(n * self.config.samples)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, reference: torch.Tensor, t: int) -> torch.Tensor:
        if self.robot is None:
            raise RuntimeError("OracleController acts on the true robot's state: run it through evaluation.track_many,"
                               " which attaches the robot (it is a floor, not a deployable controller)")
        cfg = self.config
        batch, k, h = obs.shape[0], cfg.samples, cfg.horizon_steps
        like = dict(dtype=self.robot.dtype, device=self.robot.device)
        if self.plan is None:
            self.plan = torch.zeros(batch, h, 9, **like)
        prev = torch.zeros(batch, 9, **like) if self.prev is None else self.prev
        ref = reference if reference.ndim == 3 else reference[None].expand(batch, -1, -1)
        idx = torch.clamp(torch.arange(t, t + h), max=ref.shape[1] - 1)
        target = ref[:, idx].to(**like).repeat_interleave(k, 0)  # (B K, H, 6)
        ramp = torch.linspace(0, 1, h, **like)[:, None]
        pose = torch.zeros(batch * k, 24, **like)  # step_cost reads the pose slice of an observation
        for _ in range(cfg.iterations):
            knots = torch.randn(batch, k, 2, 9, generator=self.generator, **like)
            eps = knots[:, :, :1] + (knots[:, :, 1:] - knots[:, :, :1]) * ramp  # (B, K, H, 9), smooth in time
            eps[:, 0] = 0  # the current plan is always one of the candidates
            seqs = constrain_action(self.plan[:, None] + cfg.noise_mm_s * eps, self.robot.params.max_motor_speed_mm_s)
            seqs = seqs.reshape(batch * k, h, 9)
            self.planner.load_copies(self.robot, k)  # every copy takes the true state (and noise) of now
            last = prev.repeat_interleave(k, 0)
            cost = torch.zeros(batch * k, **like)
            for i in range(h):
                self.planner.step(seqs[:, i])
                pose[:, 18:24] = self.planner.true_pose()
                cost = cost + step_cost(pose, target[:, i], seqs[:, i] - last, cfg.weights)
                last = seqs[:, i]
            self.robot_steps += batch * k * h
            cost = cost.reshape(batch, k)
            low, high = cost.min(1, keepdim=True).values, cost.max(1, keepdim=True).values
            w = torch.softmax(-(cost - low) / (cfg.temperature * (high - low) + 1e-12), 1)
            self.plan = (w[:, :, None, None] * seqs.reshape(batch, k, h, 9)).sum(1)
        action = constrain_action(self.plan[:, 0], self.robot.params.max_motor_speed_mm_s)
        self.plan = torch.cat([self.plan[:, 1:], self.plan[:, -1:]], 1)  # warm start for the next step
        self.prev = action
        return action
