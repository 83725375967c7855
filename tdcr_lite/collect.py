"""Data collection on the synthetic robot, following the paper's protocol: smooth random commands with
stochastic perturbations, many sessions, each with its own drift.

Per session:
  1. random configuration waypoints xi: a share `task_fraction` near the working (home) configuration, where the
     test letters are drawn (xi_home + U(-task_spread, task_spread) per component), the rest anywhere (bend angle
     theta_k <= theta_fraction * theta_limit, random plane). Uniform 6-D waypoints alone left the letters' region
     sparse (their configurations were 13-15 mm of motor length from the nearest sample, against 2 mm between
     neighbouring samples), and a policy trained through the surrogate exploited the model's errors there;
  2. minimum-jerk segments between them, 0.5-4 s each (stretched where the motors could not keep up), with
     occasional holds of 0.5-2 s that expose creep;
  3. mapped to motor lengths through the nominal tendon matrix, l = A_nom xi;
  4. followed by a motor-space servo a = dl_plan/dt + k_p (l_plan - l_measured) plus per-motor perturbations
     (a bias per segment, a sum of sines between 0.1 and 3 Hz, a slow random walk), then the action constraint.
All sessions run at once as one batch of robots. Commands and observations are logged; the noise-free tip pose
is logged beside them for teaching and evaluation only.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch

from .actions import constrain_action
from .kinematics import N_SECTIONS, N_TENDONS, NominalModel, home_config
from .robot import RobotParams, SyntheticTDCR


@dataclass(frozen=True)
class CollectionConfig:
    """How the dataset is collected. Times in s, angles in rad, motor quantities in mm and mm/s."""

    n_sessions: int = 40  # sessions (each with freshly drawn drift)
    duration_s: float = 30.0  # length of each session, s
    seed: int = 0  # seeds the command plans, the session physics and the robot noise
    theta_limit_rad: float = 1.0  # bend-angle limit per section, rad
    theta_fraction: float = 0.8  # waypoints stay below this fraction of the limit
    task_fraction: float = 0.75  # share of waypoints near the working (home) configuration
    task_spread_rad: float = 0.25  # those waypoints: xi_home + U(-spread, spread) per component, rad
    segment_s: tuple[float, float] = (0.5, 4.0)  # duration of a move between waypoints, s
    hold_probability: float = 0.25  # chance of a hold after a move
    hold_s: tuple[float, float] = (0.5, 2.0)  # duration of a hold, s
    servo_gain_per_s: float = 2.0  # k_p of the motor-space servo, 1/s
    speed_margin: float = 0.8  # planned motor speeds stay below this fraction of the limit
    bias_std_mm_s: float = 0.5  # per-segment velocity bias, std, mm/s
    sine_amplitude_mm_s: float = 1.0  # amplitude of each of the 3 sines per motor, max, mm/s
    sine_hz: tuple[float, float] = (0.1, 3.0)  # frequency range of the sines, Hz
    walk_std_mm_s: float = 0.05  # random-walk velocity increment per step, std, mm/s
    walk_decay: float = 0.995  # leak of the random walk per step (keeps it bounded)

    def __post_init__(self):
        if self.n_sessions < 1 or self.duration_s <= 0:
            raise ValueError("CollectionConfig: n_sessions >= 1 and duration_s > 0 required")
        if not 0 < self.theta_fraction <= 1:
            raise ValueError("CollectionConfig.theta_fraction must be in (0, 1]")
        if not 0 <= self.task_fraction <= 1 or self.task_spread_rad < 0:
            raise ValueError("CollectionConfig: task_fraction in [0, 1] and task_spread_rad >= 0 required")


def minimum_jerk(x0: np.ndarray, x1: np.ndarray, n: int) -> np.ndarray:
    """n samples (excluding x0, including x1) of the minimum-jerk path from x0 to x1. -> (n, dim)."""
    s = np.arange(1, n + 1) / n
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return x0 + shape[:, None] * (x1 - x0)


def plan_motor_path(cfg: CollectionConfig, nominal: NominalModel, max_speed_mm_s: float, dt_s: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One session's planned motor lengths (T + 1, 9) mm and per-step segment index (T,), starting straight."""
    n_steps = int(round(cfg.duration_s / dt_s))
    a_nom = nominal.tendon_matrix.cpu().numpy()
    pieces, segment_ids = [np.zeros((1, N_TENDONS))], []
    current = np.zeros(2 * N_SECTIONS)
    home = home_config()
    seg = 0
    while sum(len(p) for p in pieces) < n_steps + 1:
        theta = cfg.theta_fraction * cfg.theta_limit_rad * np.sqrt(rng.uniform(0, 1, N_SECTIONS))
        phi = rng.uniform(0, 2 * math.pi, N_SECTIONS)
        target = np.stack([-theta * np.sin(phi), theta * np.cos(phi)], -1).reshape(-1)
        # Both kinds are drawn every time, so the random stream (and the dataset) does not depend on the choice.
        near_task = home + rng.uniform(-cfg.task_spread_rad, cfg.task_spread_rad, 2 * N_SECTIONS)
        if rng.uniform() < cfg.task_fraction:
            target = near_task
        dl = np.abs(a_nom @ (target - current)).max()
        # Minimum jerk peaks at 1.875 x the mean speed: stretch the move so the motors can keep up.
        duration = max(rng.uniform(*cfg.segment_s), 1.875 * dl / (cfg.speed_margin * max_speed_mm_s))
        n = max(1, int(round(duration / dt_s)))
        pieces.append(minimum_jerk(current, target, n) @ a_nom.T)
        segment_ids += [seg] * n
        current = target
        seg += 1
        if rng.uniform() < cfg.hold_probability:
            n = max(1, int(round(rng.uniform(*cfg.hold_s) / dt_s)))
            pieces.append(np.repeat(pieces[-1][-1:], n, 0))
            segment_ids += [seg] * n
            seg += 1
    path = np.concatenate(pieces)[: n_steps + 1]
    return path, np.asarray(segment_ids[:n_steps])


def velocity_perturbation(cfg: CollectionConfig, segment_ids: np.ndarray, dt_s: float,
                          rng: np.random.Generator) -> np.ndarray:
    """Per-motor velocity perturbation (T, 9) mm/s: a bias per segment, a sum of sines, a leaky random walk."""
    n_steps = segment_ids.size
    bias = rng.normal(0, cfg.bias_std_mm_s, (segment_ids.max() + 1, N_TENDONS))[segment_ids]
    t = np.arange(n_steps)[:, None, None] * dt_s
    freq = rng.uniform(*cfg.sine_hz, (1, 3, N_TENDONS))
    amp = rng.uniform(0, cfg.sine_amplitude_mm_s, (1, 3, N_TENDONS))
    phase = rng.uniform(0, 2 * math.pi, (1, 3, N_TENDONS))
    sines = (amp * np.sin(2 * math.pi * freq * t + phase)).sum(1)
    walk = np.zeros((n_steps, N_TENDONS))
    increments = rng.normal(0, cfg.walk_std_mm_s, (n_steps, N_TENDONS))
    for k in range(1, n_steps):
        walk[k] = cfg.walk_decay * walk[k - 1] + increments[k]
    return bias + sines + walk


def follow_motor_path(robot: SyntheticTDCR, path_mm, perturbation_mm_s=None, servo_gain_per_s=None):
    """Drive every robot of the batch along planned motor lengths with the motor-space servo.

    path_mm: (B, T + 1, 9) or (T + 1, 9) planned motor lengths, mm, path[:, 0] = the current lengths.
    servo_gain_per_s: None for a deadbeat servo (reach each planned point in one step when the speed allows),
    else the proportional gain k_p, 1/s, on top of the planned velocity.
    Returns dict of numpy arrays: obs (B, T + 1, 24) with obs[:, 0] the current observation, action (B, T, 9)
    as applied, true_pose (B, T + 1, 6) noise-free, hidden_xi (B, T + 1, 6) the robot's hidden configuration
    (teaching only; a controller never sees it).
    """
    dev, dt = robot.device, robot.params.dt_s
    path = torch.as_tensor(np.asarray(path_mm), dtype=robot.dtype, device=dev)
    if path.ndim == 2:
        path = path.expand(robot.batch_size, *path.shape)
    n_steps = path.shape[1] - 1
    pert = None if perturbation_mm_s is None else torch.as_tensor(np.asarray(perturbation_mm_s), dtype=robot.dtype, device=dev)
    motor_meas = robot.last_observation[:, :N_TENDONS]
    out = {k: [] for k in ("obs", "action", "true_pose", "hidden_xi")}
    out["obs"].append(robot.last_observation.clone())
    out["true_pose"].append(robot.true_pose())
    out["hidden_xi"].append(robot.state_xi())
    for t in range(n_steps):
        if servo_gain_per_s is None:
            a = (path[:, t + 1] - motor_meas) / dt
        else:
            a = (path[:, t + 1] - path[:, t]) / dt + servo_gain_per_s * (path[:, t] - motor_meas)
        if pert is not None:
            a = a + pert[:, t]
        a = constrain_action(a, robot.params.max_motor_speed_mm_s)
        o = robot.step(a)
        motor_meas = o[:, :N_TENDONS]
        out["obs"].append(o)
        out["action"].append(a)
        out["true_pose"].append(robot.true_pose())
        out["hidden_xi"].append(robot.state_xi())
    return {k: torch.stack(v, 1).cpu().numpy() for k, v in out.items()}


def collect(cfg: CollectionConfig = CollectionConfig(), params: RobotParams = RobotParams(), device="cpu") -> dict:
    """Run the collection protocol. Returns the arrays and metadata that `data.Dataset` stores.

    obs (N, 24), action (N, 9), true_pose (N, 6), session (N,), step (N,): sessions one after another; within a
    session, action[t] is applied after observing obs[t] and obs[t + 1] is its result.
    """
    robot = SyntheticTDCR(params, session_ids=range(cfg.n_sessions), seed=cfg.seed, device=device)
    plans, perts = [], []
    for sid in range(cfg.n_sessions):
        rng = np.random.default_rng([cfg.seed, sid, 1])  # the command plan of session sid
        path, segments = plan_motor_path(cfg, robot.nominal, params.max_motor_speed_mm_s, params.dt_s, rng)
        plans.append(path)
        perts.append(velocity_perturbation(cfg, segments, params.dt_s, rng))
    rollout = follow_motor_path(robot, np.stack(plans), np.stack(perts), cfg.servo_gain_per_s)
    n_steps = rollout["action"].shape[1]
    # The last observation of each session has no action after it: log T steps of (obs_t, action_t).
    arrays = {
        "obs": rollout["obs"][:, :n_steps].reshape(-1, rollout["obs"].shape[-1]).astype(np.float32),
        "action": rollout["action"].reshape(-1, N_TENDONS).astype(np.float32),
        "true_pose": rollout["true_pose"][:, :n_steps].reshape(-1, 6).astype(np.float32),
        "session": np.repeat(np.arange(cfg.n_sessions, dtype=np.int32), n_steps),
        "step": np.tile(np.arange(n_steps, dtype=np.int32), cfg.n_sessions),
    }
    meta = {
        "collection": asdict(cfg),
        "robot_params": params.to_dict(),
        "sessions": [robot.sessions.row(b) for b in range(cfg.n_sessions)],
        "dt_s": params.dt_s,
    }
    return {"arrays": arrays, "meta": meta}
