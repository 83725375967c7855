"""Data collection on the synthetic robot, as the paper's logs were made: closed-loop tracking of shaped
end-effector paths at several time scales and gains, with stochastic perturbations in the motor commands.

Per session:
  1. pre-position (unlogged): a 3 s minimum-jerk motor move to the nominal model's home configuration;
  2. a commanded reference: a chain of pieces, each a named path type (`PATH_TYPES`: circles, squares,
     triangles, straight segments, arcs, random smooth strokes, holds) placed at random around the drawing plane
     (offset, in-plane rotation, tilt, size), reached by a straight transit from where the previous piece ended,
     and drawn at its own tip speed (log-uniform over `speed_mm_s`, slower and faster than the letters' 23-58
     mm/s). A placed piece that runs along a test path (the letters R, O, B, T, the line or the tuning figure
     eight: `exclusion_run_mm` of it within `exclusion_mm`) is drawn again. Its orientation comes from the same
     regularised IK of the nominal model as the letters' (`path_ik.solve_path_ik`), so it is reachable;
  3. tracked by the Jacobian controller of eq. (4) (`jacobian.JacobianController`), its variant (feedforward,
     feedback, hybrid), gain and damping drawn per piece, plus per-motor perturbations of the command (a bias per
     piece, a sum of sines between 0.1 and 3 Hz, a leaky random walk), then the action constraint.
All sessions run at once as one batch of robots, each with freshly drawn drift. Logged per step: o_t, a_t, the
commanded reference pose of the step (the pose the collecting controller steered o_{t+1} towards) and the
noise-free tip pose (teaching and evaluation only).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch

from .actions import constrain_action
from .jacobian import MODES, JacobianConfig, JacobianController
from .kinematics import N_TENDONS, forward_kinematics, home_config, pose_vector
from .robot import RobotParams, SyntheticTDCR
from .path_ik import solve_path_ik
from .trajectories import LETTERS, drawing_plane, letter_points, resample

PATH_TYPES = ("circle", "square", "triangle", "segment", "arc", "stroke", "hold")
EXCLUDED_PATHS = LETTERS + ("figure8",)  # the test paths and the tuning path: never in the data
PREPOSITION_S = 3.0  # the unlogged move to the home configuration, s
DOME_FLAT_MM, DOME_SLOPE = 60.0, 0.3  # the workspace boundary near the drawing plane (measured with the IK): within
#   60 mm of the home tip the plane itself is reachable; further out a point must lie 0.3 mm inside per mm beyond


@dataclass(frozen=True)
class CollectionConfig:
    """How the dataset is collected. Times in s, lengths in mm, speeds in mm/s, angles in rad, gains in 1/s."""

    n_sessions: int = 40  # sessions (each with freshly drawn drift)
    duration_s: float = 30.0  # logged length of each session, s
    seed: int = 0  # seeds the reference paths, the gains, the perturbations, the session physics and the noise
    path_types: tuple[str, ...] = PATH_TYPES  # the path types drawn from, uniformly
    speed_mm_s: tuple[float, float] = (12.0, 90.0)  # tip speed of a piece, log-uniform, mm/s (letters: 23-58)
    size_mm: tuple[float, float] = (30.0, 120.0)  # a piece's size (diameter, side, length, stroke box), mm
    offset_mm: tuple[float, float, float] = (50.0, 50.0, 25.0)  # placement of a piece's centre: home tip +
    #   U(-o, o) along the plane's horizontal, its vertical and its normal, mm; then moved inwards along the normal
    #   until no point lies outside the drawing plane (beyond it the workspace ends)
    tilt_rad: float = 0.3  # a piece's plane tilted out of the drawing plane by up to this, rad
    hold_s: tuple[float, float] = (0.5, 2.0)  # duration of a hold, s
    mode_probability: tuple[float, float, float] = (0.2, 0.3, 0.5)  # P(feedforward), P(feedback), P(hybrid)
    gain_per_s: tuple[float, float] = (1.0, 6.0)  # K of eq. (4), uniform per piece, 1/s
    damping: tuple[float, float] = (0.1, 0.5)  # relative damping of eq. (4), uniform per piece
    rotation_weight_mm_per_rad: float = 100.0  # w_R of eq. (4)'s W, mm/rad
    bias_std_mm_s: float = 0.5  # per-piece velocity bias, std, mm/s
    sine_amplitude_mm_s: float = 1.0  # amplitude of each of the 3 sines per motor, max, mm/s
    sine_hz: tuple[float, float] = (0.1, 3.0)  # frequency range of the sines, Hz
    walk_std_mm_s: float = 0.05  # random-walk velocity increment per step, std, mm/s
    walk_decay: float = 0.995  # leak of the random walk per step (keeps it bounded)
    exclusion_mm: float = 5.0  # a piece may not run within this of a test path ...
    exclusion_run_mm: float = 30.0  # ... for this much of its length, mm
    reach_tolerance_mm: float = 2.0  # the IK must meet every reference position to within this, mm
    theta_limit_rad: float = 1.0  # ... with every section's bend below this, rad

    def __post_init__(self):
        if self.n_sessions < 1 or self.duration_s <= 0:
            raise ValueError("CollectionConfig: n_sessions >= 1 and duration_s > 0 required")
        unknown = set(self.path_types) - set(PATH_TYPES)
        if not self.path_types or unknown:
            raise ValueError(f"CollectionConfig.path_types: expected a non-empty subset of {PATH_TYPES}, got "
                             f"{self.path_types}")
        if not 0 < self.speed_mm_s[0] <= self.speed_mm_s[1] or not 0 < self.size_mm[0] <= self.size_mm[1]:
            raise ValueError("CollectionConfig: speed_mm_s and size_mm must be ranges (low, high) with 0 < low <= high")
        if len(self.mode_probability) != len(MODES) or abs(sum(self.mode_probability) - 1) > 1e-9 \
                or min(self.mode_probability) < 0:
            raise ValueError(f"CollectionConfig.mode_probability: expected {len(MODES)} probabilities of {MODES} "
                             f"summing to 1, got {self.mode_probability}")


@dataclass
class Piece:
    """One piece of a session's reference: a transit and a shape, tracked with one controller setting."""

    path_type: str
    speed_mm_s: float
    steps: int  # reference steps of the piece (transit and shape)
    mode: str  # eq. (4)'s variant
    gain_per_s: float
    damping: float


def minimum_jerk(x0: np.ndarray, x1: np.ndarray, n: int) -> np.ndarray:
    """n samples (excluding x0, including x1) of the minimum-jerk path from x0 to x1. -> (n, dim)."""
    s = np.arange(1, n + 1) / n
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return x0 + shape[:, None] * (x1 - x0)


def shape_2d(path_type: str, size_mm: float, rng: np.random.Generator) -> np.ndarray:
    """A path type as a 2-D polyline (N, 2) mm centred on 0, before placement. 'hold' is a single point."""
    r = size_mm / 2
    if path_type == "circle":
        a = np.linspace(0, 2 * math.pi, 90) + rng.uniform(0, 2 * math.pi)
        return r * np.stack([np.cos(a), np.sin(a)], -1) * rng.choice([-1, 1], (1, 2))  # either direction
    if path_type in ("square", "triangle"):
        n = 4 if path_type == "square" else 3
        a = rng.uniform(0, 2 * math.pi) + np.arange(n + 1) * 2 * math.pi / n
        return r * np.stack([np.cos(a), np.sin(a)], -1)
    if path_type == "segment":
        a = rng.uniform(0, 2 * math.pi)
        return np.array([[-r, 0.0], [r, 0.0]]) @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    if path_type == "arc":
        a0, span = rng.uniform(0, 2 * math.pi), rng.uniform(math.pi / 2, 1.5 * math.pi) * rng.choice([-1, 1])
        a = a0 + np.linspace(0, span, 60)
        return r * np.stack([np.cos(a), np.sin(a)], -1)
    if path_type == "stroke":  # a smooth curve through 5 random points of the size's box
        knots = rng.uniform(-r, r, (5, 2))
        s = np.linspace(0, 4, 200)
        return np.stack([np.interp(s, np.arange(5), knots[:, d]) for d in range(2)], -1)
    if path_type == "hold":
        return np.zeros((1, 2))
    raise ValueError(f"unknown path type {path_type!r}; expected one of {PATH_TYPES}")


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def place(points_2d: np.ndarray, cfg: CollectionConfig, params: RobotParams, rng: np.random.Generator) -> np.ndarray:
    """A 2-D shape placed around the drawing plane: random offset, in-plane rotation and tilt. -> (N, 3) mm."""
    origin, u, w = drawing_plane(params)
    normal = np.cross(u, w)
    centre = origin + (rng.uniform(-1, 1, 3) * np.asarray(cfg.offset_mm)) @ np.stack([u, w, normal])
    spin = rng.uniform(0, 2 * math.pi)
    tilt_axis = math.cos(spin) * u + math.sin(spin) * w
    frame = _rotation(tilt_axis, rng.uniform(-cfg.tilt_rad, cfg.tilt_rad)) @ np.stack([u, w], 1)  # (3, 2)
    return inside_dome(centre + points_2d @ frame.T, params)


def dome_depth_mm(points_mm: np.ndarray, params: RobotParams = RobotParams()) -> float:
    """How far (mm, along the drawing plane's normal, inwards) points (N, 3) must move so that each lies inside the
    workspace boundary: the drawing plane touches it at the home tip, and it curves inwards further out, so every
    point must be DOME_SLOPE x (its in-plane distance beyond DOME_FLAT_MM) inside."""
    origin, u, w = drawing_plane(params)
    normal = np.cross(u, w)
    rel = np.asarray(points_mm, dtype=np.float64) - origin
    in_plane = np.linalg.norm(rel - np.outer(rel @ normal, normal), axis=1)
    outside = rel @ normal + DOME_SLOPE * np.maximum(0.0, in_plane - DOME_FLAT_MM)
    return max(0.0, float(outside.max()))


def inside_dome(points_mm: np.ndarray, params: RobotParams = RobotParams()) -> np.ndarray:
    """points (N, 3) mm moved inwards along the drawing plane's normal by `dome_depth_mm`."""
    origin, u, w = drawing_plane(params)
    return points_mm - dome_depth_mm(points_mm, params) * np.cross(u, w)


def excluded_paths(params: RobotParams = RobotParams(), spacing_mm: float = 1.0) -> np.ndarray:
    """The test letters, the line and the tuning figure eight as placed for evaluation, as points (M, 3) mm."""
    return np.concatenate([letter_points(n, spacing_mm, params) for n in EXCLUDED_PATHS])


def longest_run_near(path_mm: np.ndarray, others_mm: np.ndarray, within_mm: float) -> float:
    """The longest stretch of a path (N, 3), in mm of its arc length, that stays within within_mm of others (M, 3)."""
    dense = resample(path_mm, 1.0) if len(path_mm) > 1 else np.asarray(path_mm, dtype=np.float64)
    others_mm = np.asarray(others_mm, dtype=np.float64)
    # only the points in the path's box grown by within_mm can be that near: the same answer, far fewer distances
    box = ((others_mm >= dense.min(0) - within_mm) & (others_mm <= dense.max(0) + within_mm)).all(1)
    others_mm = others_mm[box]
    if not len(others_mm):
        near = np.zeros(len(dense), dtype=bool)
    else:
        near = np.concatenate([((chunk[:, None, :] - others_mm[None]) ** 2).sum(-1).min(1) < within_mm**2
                               for chunk in np.array_split(dense, max(1, len(dense) // 1000))])
    best = run = 0
    for flag in near:
        run = run + 1 if flag else 0
        best = max(best, run)
    return float(max(best - 1, 0)) if len(dense) > 1 else (math.inf if near.any() else 0.0)


def _arc_tail(points: np.ndarray, length_mm: float) -> np.ndarray:
    """The last points of a path (N, 3) that span at least length_mm of arc length (all of it if shorter)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)[::-1].cumsum()
    k = int(np.searchsorted(seg, length_mm)) + 1
    return points[-(k + 1):]


def plan_session(cfg: CollectionConfig, params: RobotParams, rng: np.random.Generator, start_mm: np.ndarray,
                 excluded: np.ndarray, max_tries: int = 100) -> tuple[np.ndarray, list]:
    """One session's commanded reference positions (T + 1, 3) mm from start_mm, and its pieces [Piece]."""
    n_points = int(round(cfg.duration_s / params.dt_s)) + 1
    positions, pieces, current = [start_mm[None]], [], np.asarray(start_mm, dtype=np.float64)
    total = 1
    while total < n_points:
        path_type = cfg.path_types[rng.integers(len(cfg.path_types))]
        step = math.exp(rng.uniform(*np.log(cfg.speed_mm_s))) * params.dt_s  # mm per control step
        # the exclusion is checked on the reference as it will be logged, joined to the end of the one before
        tail = _arc_tail(np.concatenate(positions[-3:]), cfg.exclusion_run_mm)
        for _ in range(max_tries):
            shape = place(shape_2d(path_type, rng.uniform(*cfg.size_mm), rng), cfg, params, rng)
            candidate = np.concatenate([current[None], shape])  # the transit, then the shape
            points = resample(candidate, step, fillet_mm=min(4.0, step))[1:]
            if longest_run_near(np.concatenate([tail, points]), excluded, cfg.exclusion_mm) < cfg.exclusion_run_mm:
                break
        else:
            raise RuntimeError(f"collection: no placement of a {path_type} in {max_tries} tries keeps clear of the "
                               "test paths; widen offset_mm")
        if path_type == "hold":  # the transit, then the hold
            hold = np.repeat(candidate[-1:], max(1, int(round(rng.uniform(*cfg.hold_s) / params.dt_s))), 0)
            points = np.concatenate([points, hold])
        if len(points) == 0:
            points = candidate[-1:]
        mode = MODES[rng.choice(len(MODES), p=cfg.mode_probability)]
        pieces.append(Piece(path_type, step / params.dt_s, len(points), mode, float(rng.uniform(*cfg.gain_per_s)),
                            float(rng.uniform(*cfg.damping))))
        positions.append(points)
        total += len(points)
        current = points[-1]
    return np.concatenate(positions)[:n_points], pieces


def piece_index(pieces: list, n_steps: int) -> np.ndarray:
    """The piece each of a session's n_steps control steps belongs to (n_steps,). Step 0 steers towards the
    start point, which opens the first piece."""
    ids = np.concatenate([[0]] + [np.full(p.steps, k) for k, p in enumerate(pieces)])
    return ids[:n_steps]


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


def follow_motor_path(robot: SyntheticTDCR, path_mm):
    """Drive every robot of the batch along planned motor lengths with a deadbeat motor-space servo (each planned
    point reached in one step when the speed allows): the pre-positioning move, and the calibration experiments.

    path_mm: (B, T + 1, 9) or (T + 1, 9) planned motor lengths, mm, path[:, 0] = the current lengths.
    Returns dict of numpy arrays: obs (B, T + 1, 24) with obs[:, 0] the current observation, action (B, T, 9)
    as applied, true_pose (B, T + 1, 6) noise-free, hidden_xi (B, T + 1, 6) the robot's hidden configuration
    (teaching only; a controller never sees it).
    """
    dev, dt = robot.device, robot.params.dt_s
    path = torch.as_tensor(np.asarray(path_mm), dtype=robot.dtype, device=dev)
    if path.ndim == 2:
        path = path.expand(robot.batch_size, *path.shape)
    n_steps = path.shape[1] - 1
    motor_meas = robot.last_observation[:, :N_TENDONS]
    out = {k: [] for k in ("obs", "action", "true_pose", "hidden_xi")}
    out["obs"].append(robot.last_observation.clone())
    out["true_pose"].append(robot.true_pose())
    out["hidden_xi"].append(robot.state_xi())
    for t in range(n_steps):
        a = constrain_action((path[:, t + 1] - motor_meas) / dt, robot.params.max_motor_speed_mm_s)
        o = robot.step(a)
        motor_meas = o[:, :N_TENDONS]
        out["obs"].append(o)
        out["action"].append(a)
        out["true_pose"].append(robot.true_pose())
        out["hidden_xi"].append(robot.state_xi())
    return {k: torch.stack(v, 1).cpu().numpy() for k, v in out.items()}


def preposition(robot: SyntheticTDCR, config_rad) -> None:
    """Move every robot from straight to the nominal motor lengths of config_rad (6,) or (B, 6) in PREPOSITION_S."""
    xi = torch.as_tensor(np.asarray(config_rad), dtype=torch.float64).expand(robot.batch_size, 6)
    target = robot.nominal.motors(xi).numpy()
    n_move = int(round(PREPOSITION_S / robot.params.dt_s))
    start = robot.last_observation[:, :N_TENDONS].cpu().numpy()
    follow_motor_path(robot, np.stack([np.concatenate([s[None], minimum_jerk(s, l, n_move)]) for s, l in zip(start, target)]))


def reference_poses(positions_mm: np.ndarray, params: RobotParams, cfg: CollectionConfig) -> np.ndarray:
    """Full reference poses (B, T, 6) for position paths (B, T, 3) from the home configuration: positions as
    given, orientations from the letters' regularised IK. Refuses a path the IK cannot meet."""
    xi, resid = solve_path_ik(positions_mm, params, w_smooth=1.0, iterations=3, xi_start=home_config())
    theta = np.linalg.norm(xi.reshape(*xi.shape[:2], 3, 2), axis=-1).max(-1)
    bad = (resid > cfg.reach_tolerance_mm) | (theta > cfg.theta_limit_rad)
    if bad.any():
        b, k = map(int, np.argwhere(bad)[0])
        raise ValueError(f"collection: session {b}'s reference leaves the reachable workspace at step {k} "
                         f"(IK misses it by {resid[b, k]:.1f} mm, bend {theta[b, k]:.2f} rad): narrow offset_mm or size_mm")
    _, rot = forward_kinematics(torch.as_tensor(xi), params.nominal_model().lengths_mm)
    return pose_vector(torch.as_tensor(positions_mm, dtype=torch.float64), rot).numpy()


def session_plans(cfg: CollectionConfig, params: RobotParams = RobotParams()) -> list:
    """Each session's plan: (reference positions (T + 1, 3) mm, [Piece], perturbation (T, 9) mm/s), drawn from
    the session's own random stream."""
    n_steps = int(round(cfg.duration_s / params.dt_s))
    start = forward_kinematics(torch.as_tensor(home_config()), params.nominal_model().lengths_mm)[0].numpy()
    excluded = excluded_paths(params)
    plans = []
    for sid in range(cfg.n_sessions):
        rng = np.random.default_rng([cfg.seed, sid, 1])  # the plan of session sid
        positions, pieces = plan_session(cfg, params, rng, start, excluded)
        plans.append((positions, pieces, velocity_perturbation(cfg, piece_index(pieces, n_steps), params.dt_s, rng)))
    return plans


def gain_schedule(pieces_per_session: list, n_steps: int) -> tuple[tuple, ...]:
    """Per step and session, eq. (4)'s (feedforward coefficient, gain 1/s, damping): three arrays (T, B)."""
    out = []
    for pieces in pieces_per_session:
        idx = piece_index(pieces, n_steps)
        ff = np.array([0.0 if p.mode == "feedback" else 1.0 for p in pieces])[idx]
        gain = np.array([0.0 if p.mode == "feedforward" else p.gain_per_s for p in pieces])[idx]
        out.append((ff, gain, np.array([p.damping for p in pieces])[idx]))
    return tuple(np.stack([o[k] for o in out], 1) for k in range(3))


def track_references(robot: SyntheticTDCR, references: np.ndarray, schedule: tuple, perturbation_mm_s: np.ndarray,
                     rotation_weight_mm_per_rad: float, on_step=None) -> dict:
    """The collecting controller: eq. (4) with per-step settings along references (B, T + 1, 6), plus the
    perturbations (B, T, 9) mm/s, then the action constraint. on_step(robot), if given, sees the robot after every
    step. Returns obs (B, T + 1, 24), action (B, T, 9), true_pose (B, T + 1, 6)."""
    controller = JacobianController(JacobianConfig(rotation_weight_mm_per_rad=rotation_weight_mm_per_rad),
                                    robot.params)
    ref = torch.as_tensor(references, dtype=torch.float64)
    ff, gain, damping = (torch.as_tensor(x, dtype=torch.float64) for x in schedule)
    pert = torch.as_tensor(perturbation_mm_s, dtype=torch.float64)
    obs, out = robot.last_observation, {"obs": [robot.last_observation], "action": [], "true_pose": [robot.true_pose()]}
    for t in range(pert.shape[1]):
        a = controller.law(obs, ref[:, t], ref[:, t + 1], ff[t][:, None], gain[t][:, None], damping[t] ** 2)
        a = constrain_action(a + pert[:, t], robot.params.max_motor_speed_mm_s)
        obs = robot.step(a)
        if on_step is not None:
            on_step(robot)
        out["obs"].append(obs)
        out["action"].append(a)
        out["true_pose"].append(robot.true_pose())
    return {k: torch.stack(v, 1).cpu().numpy() for k, v in out.items()}


def collect(cfg: CollectionConfig = CollectionConfig(), params: RobotParams = RobotParams(), device="cpu") -> dict:
    """Run the collection protocol. Returns the arrays and metadata that `data.Dataset` stores.

    obs (N, 24), action (N, 9), reference (N, 6), true_pose (N, 6), session (N,), step (N,): sessions one after
    another; within a session, action[t] is applied after observing obs[t], obs[t + 1] is its result and
    reference[t] the pose it was commanded to reach.
    """
    robot = SyntheticTDCR(params, session_ids=range(cfg.n_sessions), seed=cfg.seed, device=device)
    plans = session_plans(cfg, params)
    references = reference_poses(np.stack([p[0] for p in plans]), params, cfg)  # (B, T + 1, 6)
    n_steps = references.shape[1] - 1
    preposition(robot, home_config())
    run = track_references(robot, references, gain_schedule([p[1] for p in plans], n_steps),
                           np.stack([p[2] for p in plans]), cfg.rotation_weight_mm_per_rad)
    # the last observation of each session has no action after it: log T steps of (o_t, a_t, T*_t)
    arrays = {
        "obs": run["obs"][:, :n_steps].reshape(-1, run["obs"].shape[-1]).astype(np.float32),
        "action": run["action"].reshape(-1, N_TENDONS).astype(np.float32),
        "reference": references[:, :n_steps].reshape(-1, 6).astype(np.float32),
        "true_pose": run["true_pose"][:, :n_steps].reshape(-1, 6).astype(np.float32),
        "session": np.repeat(np.arange(cfg.n_sessions, dtype=np.int32), n_steps),
        "step": np.tile(np.arange(n_steps, dtype=np.int32), cfg.n_sessions),
    }
    meta = {
        "collection": asdict(cfg),
        "robot_params": params.to_dict(),
        "sessions": [robot.sessions.row(b) for b in range(cfg.n_sessions)],
        "pieces": [[asdict(p) for p in plan[1]] for plan in plans],
        "dt_s": params.dt_s,
    }
    return {"arrays": arrays, "meta": meta}
