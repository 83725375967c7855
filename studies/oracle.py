"""An oracle: model predictive control through exact copies of the true robot. Privileged, never deployable.

No real controller can do this: at every control step it copies the robot's full hidden state (hysteresis, slack,
backbone modes, stick state, drift, the sensor's latency buffer, the noise to come) into K planning robots, tries K
action sequences of H steps on them, and applies the first action of the refined plan. Its error is a floor for
this robot: what its motor speed limit, lag, play and latency allow, against which a learned controller's error is
measured (how much of the achievable accuracy it reaches).

The planner is MPPI (`studies.mpc`: smooth sampled action sequences around a warm-started plan, scored by
the pose part of the policies' eq. (9), cost-weighted into the new plan) with the sequences played on the copies'
true poses. Every control step costs K x H x iterations robot steps.

It acts on the true state, so it refuses to act until `evaluation.track_many` has attached the robot it controls.
"""
from __future__ import annotations

import torch

from tdcr_lite.bptt import step_cost
from tdcr_lite.robot import SyntheticTDCR

from .mpc import MPPIConfig, advance, horizon_targets, refine, sample_sequences


class OracleController:
    """act(obs (B, 24), reference (B, T, 6), t) -> (B, 9) mm/s, planned through copies of the attached robot.
    `robot_steps` counts the planning robot-steps taken (K x H x iterations per robot and control step)."""

    privileged = True  # reads the true robot's hidden state: a floor, never a deployable controller

    def __init__(self, config: MPPIConfig = MPPIConfig()):
        self.config = config
        self.robot = None
        self.reset()

    def attach(self, robot: SyntheticTDCR) -> None:
        """Plan through copies of this robot (`evaluation.track_many` attaches the robot it runs)."""
        seeds = robot.robot_seeds
        if seeds is None:
            raise ValueError("OracleController: needs a robot with one seed per robot, whose copies see its noise")
        cfg, batch = self.config, robot.batch_size
        self.robot = robot
        rows = [b for b in range(batch) for _ in range(cfg.samples)]
        self.planner = SyntheticTDCR(robot.params, robot.sessions.session_ids[rows], [seeds[b] for b in rows],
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
        max_speed = self.robot.params.max_motor_speed_mm_s
        if self.plan is None:
            self.plan = torch.zeros(batch, h, 9, **like)
        prev = torch.zeros(batch, 9, **like) if self.prev is None else self.prev
        target = horizon_targets(reference, t, cfg, batch, **like)
        pose = torch.zeros(batch * k, 24, **like)  # step_cost reads the pose slice of an observation
        for _ in range(cfg.iterations):
            seqs = sample_sequences(self.plan, cfg, self.generator, max_speed)
            self.planner.load_copies(self.robot, k)  # every copy takes the true state (and noise) of now
            last = prev.repeat_interleave(k, 0)
            cost = torch.zeros(batch * k, **like)
            for i in range(h):
                self.planner.step(seqs[:, i])
                pose[:, 18:24] = self.planner.true_pose()
                cost = cost + step_cost(pose, target[:, i], seqs[:, i] - last, cfg.weights, action=seqs[:, i])
                last = seqs[:, i]
            self.robot_steps += batch * k * h
            self.plan = refine(seqs, cost, cfg)
        action, self.plan = advance(self.plan, max_speed)
        self.prev = action
        return action
