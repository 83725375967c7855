"""The synthetic tendon-driven continuum robot: the ground truth for data collection and every evaluation.

A batch of B robots (one per session) is stepped at 50 Hz. Each step of 20 ms runs this chain:

    action a (B, 9) mm/s --constraint--> motor velocity, clipped --> motor lengths l (B, 9) mm, position limits
      + session offsets and a slow random walk (drift)                         x = l + d
      --> Prandtl-Ishlinskii hysteresis: play operators y_i <- max(x - rho h_i, min(x + rho h_i, y_i)),
          friction rho = 1 + beta * (bend angle along the tendon's route), capstan loss exp(-mu * bend)
                                                                               q = exp(-mu b) * sum_i w_i y_i
      --> slack-aware statics: xi* = argmin 0.5 |xi|^2 + 0.5 k_t sum_j [q_j + p - (A_true xi)_j]_+^2
          (tendons only pull; small active-set solve, warm-started from the last taut set)
      --> viscoelastic backbone: an under-damped mode (omega_n, zeta) and a slow creep (tau_s), both
          discretised exactly (zero-order hold)
      --> stick-slip: the configuration moves only once pulled past a static threshold, then lags by a kinetic one
      --> PCC forward kinematics with the true (not nominal) geometry --> true tip pose
      --> motion capture: registration error, noise, latency of 2-4 steps; encoder quantisation.

Observation o_t (B, 24) = (motor lengths l (9, mm), motor velocities v (9, mm/s), tip position (3, mm), tip
rotation vector (3, rad)); see `OBS_SLICES`. The hidden state (`SyntheticTDCR.state`) makes the robot
non-Markovian in o_t; it is exposed for teaching and must never be fed to a controller.

Every parameter lives in `RobotParams` (units and meaning on each field). Per-session variations (drift) are
drawn by `draw_sessions` from (seed, session id), so a session's parameters do not depend on the batch it runs
in. The per-step noise (offset random walk, mocap noise) comes from torch generators reset by `reset()`: with one
integer `seed`, one generator for the whole batch (data collection); with one seed per robot, each robot draws
exactly the stream a robot alone with that seed draws, so a batch of independent runs (`evaluation.track_many`)
reproduces each run made alone.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch

from . import so3
from .actions import MAX_MOTOR_SPEED_MM_S, check_action, constrain_action
from .kinematics import (
    N_SECTIONS,
    N_TENDONS,
    TENDONS_PER_SECTION,
    Geometry,
    NominalModel,
    forward_kinematics,
    pose_vector,
    section_torsion,
    tendon_section_routing,
)

OBS_DIM = 24
ACTION_DIM = N_TENDONS
OBS_SLICES = {
    "motor_mm": slice(0, 9),
    "motor_velocity_mm_s": slice(9, 18),
    "position_mm": slice(18, 21),
    "rotvec_rad": slice(21, 24),
}
POSE_SLICE = slice(18, 24)
OBS_NAMES = (
    [f"l{j}_mm" for j in range(9)]
    + [f"v{j}_mm_s" for j in range(9)]
    + ["x_mm", "y_mm", "z_mm", "rx_rad", "ry_rad", "rz_rad"]
)


@dataclass(frozen=True)
class RobotParams:
    """Every constant of the synthetic robot; what each models and the calibration targets: docs/robot.md
    (asserted in tests/test_calibration.py).

    Calibrated so that the swept Jacobian baseline fails the way the paper's does: a lag-dominated backbone (85 %
    of the motion follows a 0.6 s creep), wide play and 2-4 steps of mocap latency bring its best gain to ~24 mm
    on the tuning figure eight (with narrower play, less lag and less latency a tuned hybrid controller tracked
    within ~7 mm), with the error growing as the gain is raised.
    """

    # --- timing and nominal geometry
    dt_s: float = 0.02  # control period, s (50 Hz)
    section_lengths_mm: tuple[float, float, float] = (200.0, 200.0, 200.0)  # backbone length per section, mm
    pitch_radius_mm: float = 42.0  # distance of the tendons from the backbone, mm
    first_tendon_angle_deg: tuple[float, float, float] = (0.0, 80.0, 40.0)  # angle of tendon 0 of each group, deg
    # --- the true robot differs from the nominal one (drawn once from geometry_seed)
    geometry_seed: int = 2024  # seed of the true robot's geometry errors
    radius_error_frac: float = 0.08  # tendon radius error, uniform +- fraction
    angle_error_deg: float = 3.0  # tendon angle error, uniform +- deg
    length_error_frac: float = 0.02  # section length error, uniform +- fraction
    section_torsion_per_rad: float = 0.0  # section k turns about its axis by this x the bend beyond it, rad/rad
    #   (`kinematics.section_torsion`; PCC and the nominal model have none: 0, the shipped robot)
    # --- motors
    max_motor_speed_mm_s: float = MAX_MOTOR_SPEED_MM_S  # velocity limit of the motors and of the constraint, mm/s
    motor_limits_mm: tuple[float, float, float] = (45.0, 90.0, 135.0)  # |l| limit per group (section), mm
    encoder_resolution_mm: float = 0.005  # motor length quantisation, mm
    # --- drift
    offset_std_mm: float = 0.7  # per-session zero offset of each tendon, std, mm
    offset_walk_mm_per_sqrt_s: float = 0.02  # within-session random walk of the offsets, mm/sqrt(s)
    # --- hysteresis, friction, capstan
    play_widths_mm: tuple[float, ...] = (0.45, 1.2, 2.4, 3.9)  # half-widths h_i of the play operators, mm
    play_weights: tuple[float, ...] = (0.35, 0.30, 0.20, 0.15)  # weights w_i of the play operators (sum 1)
    friction_per_rad: float = 0.6  # beta: play widths grow by (1 + beta * route bend angle), 1/rad
    capstan_per_rad: float = 0.15  # mu: transmission loss exp(-mu * route bend angle), 1/rad
    # --- statics (tendons only pull)
    tendon_stiffness_ratio: float = 30.0  # k_t r^2 / K: tendon stiffness relative to backbone bending stiffness
    pretension_mm: float = 1.5  # tendon pretension expressed as stretch at straight, mm
    active_set_iterations: int = 8  # max active-set passes per step (warm-started: usually 1; cold: <= 5 seen)
    # --- viscoelastic backbone
    creep_fraction: float = 0.85  # share of the configuration that follows the slow creep
    creep_time_constant_s: float = 0.6  # tau_s of the creep, s
    mode_frequency_hz: float = 1.5  # natural frequency of the under-damped mode, Hz
    mode_damping_ratio: float = 0.15  # damping ratio zeta of that mode
    # --- stick-slip (per section, on the bend vector)
    static_friction_rad: float = 0.008  # break-away threshold, rad
    kinetic_friction_rad: float = 0.003  # lag while sliding, rad
    # --- sensing (motion capture)
    position_noise_mm: float = 0.2  # mocap position noise, std, mm
    orientation_noise_deg: float = 0.1  # mocap orientation noise, std per axis, deg
    latency_steps: tuple[int, int] = (2, 4)  # mocap latency drawn per session in [lo, hi], steps
    registration_position_mm: float = 0.3  # per-session mocap registration offset, std, mm
    registration_rotation_deg: float = 0.2  # per-session mocap registration rotation, std per axis, deg
    # --- session-to-session variation
    session_width_scale: tuple[float, float] = (0.7, 1.3)  # play widths x U(lo, hi) per tendon and session
    session_friction_spread: float = 0.3  # beta, mu x (1 +- U(spread)) per session
    session_pretension_spread: float = 0.3  # pretension x (1 +- U(spread)) per tendon and session
    session_dynamics_spread: float = 0.15  # tau_s, omega_n, zeta x (1 +- U(spread)) per session

    def __post_init__(self):
        if len(self.play_widths_mm) != len(self.play_weights):
            raise ValueError("RobotParams: play_widths_mm and play_weights must have the same length")
        if abs(sum(self.play_weights) - 1.0) > 1e-9:
            raise ValueError(f"RobotParams.play_weights must sum to 1, got {sum(self.play_weights)}")
        no_stick_slip = self.kinetic_friction_rad == 0 and self.static_friction_rad == 0
        if not (no_stick_slip or 0 < self.kinetic_friction_rad <= self.static_friction_rad):
            raise ValueError("RobotParams: need 0 < kinetic_friction_rad <= static_friction_rad (or both 0)")
        lo, hi = self.latency_steps
        if not 0 <= lo <= hi:
            raise ValueError(f"RobotParams.latency_steps: need 0 <= lo <= hi, got {self.latency_steps}")
        if self.dt_s <= 0 or self.max_motor_speed_mm_s <= 0:
            raise ValueError("RobotParams: dt_s and max_motor_speed_mm_s must be positive")

    def nominal_geometry(self) -> Geometry:
        return Geometry.regular(self.section_lengths_mm, self.pitch_radius_mm, self.first_tendon_angle_deg)

    def true_geometry(self) -> Geometry:
        rng = np.random.default_rng(self.geometry_seed)
        return self.nominal_geometry().perturbed(
            rng, self.radius_error_frac, math.radians(self.angle_error_deg), self.length_error_frac
        )

    def nominal_model(self, dtype=torch.float64, device=None) -> NominalModel:
        return NominalModel(self.nominal_geometry(), dtype, device)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "RobotParams":
        names = {f.name: f for f in dataclasses.fields(RobotParams)}
        unknown = set(d) - set(names)
        if unknown:
            raise ValueError(f"RobotParams: unknown field(s) {sorted(unknown)}")
        return RobotParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def true_tip_kinematics(params: RobotParams, lengths_mm: torch.Tensor):
    """The true robot's tip kinematics: xi (..., 6) rad -> (position (..., 3) mm, rotation (..., 3, 3)), PCC with
    lengths_mm (its true section lengths) and params' section torsion."""
    c = params.section_torsion_per_rad
    if not c:
        return lambda xi: forward_kinematics(xi, lengths_mm)
    return lambda xi: forward_kinematics(xi, lengths_mm, section_torsion(xi, c))


@dataclass
class SessionParams:
    """Per-session physics, one row per robot of the batch (numpy, float64)."""

    session_ids: np.ndarray  # (B,) int
    play_widths_mm: np.ndarray  # (B, 9, n_play) half-widths of the play operators, mm
    friction_per_rad: np.ndarray  # (B,) beta, 1/rad
    capstan_per_rad: np.ndarray  # (B,) mu, 1/rad
    pretension_mm: np.ndarray  # (B, 9) mm
    creep_time_constant_s: np.ndarray  # (B,) s
    mode_frequency_hz: np.ndarray  # (B,) Hz
    mode_damping_ratio: np.ndarray  # (B,)
    offsets_mm: np.ndarray  # (B, 9) zero offset of each tendon, mm
    registration_rotvec_rad: np.ndarray  # (B, 3) mocap registration rotation, rad
    registration_offset_mm: np.ndarray  # (B, 3) mocap registration offset, mm
    latency_steps: np.ndarray  # (B,) int

    def row(self, b: int) -> dict:
        """Session b as plain Python values (for file metadata)."""
        return {f.name: getattr(self, f.name)[b].tolist() for f in dataclasses.fields(self)}


def draw_sessions(params: RobotParams, session_ids, seed: int) -> SessionParams:
    """Draw the physics of each session from numpy's generator seeded with (seed, session id)."""
    ids = np.asarray(session_ids, dtype=np.int64).reshape(-1)
    if ids.size == 0:
        raise ValueError("session_ids: need at least one session")
    rows = []
    n_play = len(params.play_widths_mm)
    for sid in ids:
        rng = np.random.default_rng([int(seed), int(sid)])
        spread = lambda s, size=None: 1.0 + rng.uniform(-s, s, size)  # noqa: E731
        lo, hi = params.session_width_scale
        rows.append(
            dict(
                play_widths_mm=np.asarray(params.play_widths_mm)[None, :] * rng.uniform(lo, hi, (N_TENDONS, 1)),
                friction_per_rad=params.friction_per_rad * spread(params.session_friction_spread),
                capstan_per_rad=params.capstan_per_rad * spread(params.session_friction_spread),
                pretension_mm=params.pretension_mm * spread(params.session_pretension_spread, N_TENDONS),
                creep_time_constant_s=params.creep_time_constant_s * spread(params.session_dynamics_spread),
                mode_frequency_hz=params.mode_frequency_hz * spread(params.session_dynamics_spread),
                mode_damping_ratio=params.mode_damping_ratio * spread(params.session_dynamics_spread),
                offsets_mm=rng.normal(0.0, params.offset_std_mm, N_TENDONS),
                registration_rotvec_rad=rng.normal(0.0, math.radians(params.registration_rotation_deg), 3),
                registration_offset_mm=rng.normal(0.0, params.registration_position_mm, 3),
                latency_steps=rng.integers(params.latency_steps[0], params.latency_steps[1] + 1),
            )
        )
    out = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    assert out["play_widths_mm"].shape == (ids.size, N_TENDONS, n_play)
    return SessionParams(session_ids=ids, **out)


@dataclass
class RobotState:
    """Hidden state of the batch (copies; for teaching and tests, never for controllers). Shapes lead with B."""

    step: int  # steps since reset
    motor_mm: torch.Tensor  # (B, 9) true motor lengths, mm
    drift_mm: torch.Tensor  # (B, 9) offset + random walk added to the motor lengths, mm
    play_mm: torch.Tensor  # (B, 9, n_play) play-operator outputs, mm
    effective_pull_mm: torch.Tensor  # (B, 9) q, the tendon pull after hysteresis and capstan loss, mm
    taut: torch.Tensor  # (B, 9) bool, tendons under tension
    xi_static: torch.Tensor  # (B, 6) quasi-static configuration, rad
    mode: torch.Tensor  # (B, 2, 6) position and velocity of the under-damped mode, rad and rad/s
    creep: torch.Tensor  # (B, 6) slow creep state, rad
    xi: torch.Tensor  # (B, 6) configuration after stick-slip (the robot's shape), rad
    sliding: torch.Tensor  # (B, 3) bool, sections currently slipping


class SyntheticTDCR:
    """A batch of synthetic robots, one per session. float64 by default; runs unchanged on cuda.

    robot = SyntheticTDCR(RobotParams(), session_ids=[0, 1], seed=0)
    obs = robot.reset()            # (B, 24)
    obs = robot.step(action)       # action (B, 9) motor velocities, mm/s
    robot.true_pose()              # (B, 6) noise-free, latency-free tip pose (evaluation ground truth)
    """

    def __init__(self, params: RobotParams = RobotParams(), session_ids=(0,), seed=0, *,
                 dtype: torch.dtype = torch.float64, device="cpu"):
        """seed: an int (one noise generator for the batch, sessions drawn from (seed, id)), or one int per robot
        (robot b: its session drawn from (seed[b], id[b]) and its own noise stream, as if it ran alone)."""
        self.params = params
        self.dtype, self.device = dtype, torch.device(device)
        ids = np.asarray(session_ids, dtype=np.int64).reshape(-1)
        if np.ndim(seed) == 0:
            self.seed, self._robot_seeds = int(seed), None
            self.sessions = draw_sessions(params, ids, self.seed)
        else:
            seeds = [int(s) for s in np.asarray(seed).reshape(-1)]
            if len(seeds) != ids.size:
                raise ValueError(f"seed: expected one int or one per robot ({ids.size}), got {len(seeds)} seeds")
            self.seed, self._robot_seeds = seeds, seeds
            rows = [draw_sessions(params, [sid], s) for sid, s in zip(ids, seeds)]
            self.sessions = SessionParams(**{f.name: np.concatenate([getattr(r, f.name) for r in rows])
                                             for f in dataclasses.fields(SessionParams)})
            # one generator per distinct seed; robots with the same seed share its draws (each draws them alone)
            self._stream_seeds = sorted(set(seeds))
            self._stream_of_robot = torch.as_tensor([self._stream_seeds.index(s) for s in seeds], device=self.device)
        self.batch_size = int(self.sessions.session_ids.size)
        self.nominal = params.nominal_model(dtype, self.device)
        self.true_geometry = params.true_geometry()
        self._build_constants()
        self.reset()

    # ------------------------------------------------------------------ setup
    def _t(self, x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x, dtype=np.float64), dtype=self.dtype, device=self.device)

    def _build_constants(self):
        p, s, dt = self.params, self.sessions, self.params.dt_s
        t = self._t
        self.A = self.true_geometry.tendon_matrix(self.dtype, self.device)  # (9, 6)
        self.lengths = self.true_geometry.lengths(self.dtype, self.device)  # (3,)
        # Outer products A_j^T A_j flattened, so that sum_j m_j A_j^T A_j is one matmul with the taut mask m.
        self.A_outer = (self.A[:, :, None] * self.A[:, None, :]).reshape(N_TENDONS, -1)  # (9, 36)
        self._eye6 = torch.eye(6, dtype=self.dtype, device=self.device)
        self._inverse_cache = None  # (taut set, system inverse) of the last statics solve
        self.k_t = p.tendon_stiffness_ratio / p.pitch_radius_mm**2  # 1/mm^2 (backbone stiffness K = I)
        self.route = t(tendon_section_routing())  # (9, 3)
        self.limits = t(np.repeat(p.motor_limits_mm, TENDONS_PER_SECTION))  # (9,)
        self.widths = t(s.play_widths_mm)  # (B, 9, n)
        self.weights = t(p.play_weights)  # (n,)
        self.beta = t(s.friction_per_rad)[:, None]
        self.mu = t(s.capstan_per_rad)[:, None]
        self.pretension = t(s.pretension_mm)
        self.offsets = t(s.offsets_mm)
        self.walk_std = p.offset_walk_mm_per_sqrt_s * math.sqrt(dt)
        # Creep: exact first-order decay.
        self.creep_decay = torch.exp(-dt / t(s.creep_time_constant_s))[:, None]
        # Under-damped mode x'' + 2 zeta w x' + w^2 x = w^2 u, zero-order hold: z+ = Phi z + Gamma u, exactly.
        w = 2 * math.pi * s.mode_frequency_hz
        zeta = s.mode_damping_ratio
        a_c = np.zeros((self.batch_size, 2, 2))
        a_c[:, 0, 1] = 1.0
        a_c[:, 1, 0] = -(w**2)
        a_c[:, 1, 1] = -2 * zeta * w
        b_c = np.stack([np.zeros_like(w), w**2], -1)[..., None]  # (B, 2, 1)
        phi = torch.linalg.matrix_exp(torch.as_tensor(a_c * dt, dtype=torch.float64))
        gamma = torch.linalg.solve(torch.as_tensor(a_c), (phi - torch.eye(2, dtype=torch.float64)) @ torch.as_tensor(b_c))
        self.mode_phi = phi.to(self.dtype).to(self.device)  # (B, 2, 2), acts on the (B, 2, 6) mode state
        self.mode_gamma = gamma.to(self.dtype).to(self.device)  # (B, 2, 1)
        self.creep_fraction = p.creep_fraction
        # Sensing.
        self.reg_rot = so3.exp(t(s.registration_rotvec_rad))  # (B, 3, 3)
        self.reg_off = t(s.registration_offset_mm)
        self.latency = torch.as_tensor(s.latency_steps, dtype=torch.long, device=self.device)
        self.buffer_len = int(p.latency_steps[1]) + 1
        self._rows = torch.arange(self.batch_size, device=self.device)
        self.noise_scale = torch.cat([
            torch.full((N_TENDONS,), self.walk_std), torch.full((3,), p.position_noise_mm),
            torch.full((3,), math.radians(p.orientation_noise_deg)),
        ]).to(self.dtype).to(self.device)

    # ------------------------------------------------------------------ public API
    def reset(self, motor_mm=None) -> torch.Tensor:
        """Restart every session at rest with motor lengths motor_mm (B, 9) or (9,) mm (default: zeros, straight).

        The play operators start centred (no preload), the backbone at its quasi-static shape. Resets the noise
        generator to the seed, so a reset robot replays exactly.
        """
        B = self.batch_size
        if self._robot_seeds is None:
            self.generator = torch.Generator(device=self.device).manual_seed(self.seed)
        else:
            self.generators = [torch.Generator(device=self.device).manual_seed(s) for s in self._stream_seeds]
        if motor_mm is None:
            motor = torch.zeros(B, N_TENDONS, dtype=self.dtype, device=self.device)
        else:
            motor = torch.as_tensor(motor_mm, dtype=self.dtype, device=self.device).expand(B, N_TENDONS).clone()
            if not bool(torch.isfinite(motor).all()):
                raise ValueError("reset(motor_mm): NaN or inf motor length")
            if bool((motor.abs() > self.limits).any()):
                raise ValueError(f"reset(motor_mm): beyond the motor limits {self.params.motor_limits_mm} mm per group")
        self._step = 0
        self.motor = motor
        self.walk = torch.zeros_like(motor)
        x = motor + self.offsets
        self.play = x[..., None].expand(B, N_TENDONS, self.weights.numel()).clone()
        self.taut = torch.ones(B, N_TENDONS, dtype=torch.bool, device=self.device)
        self.bend_route = torch.zeros_like(motor)
        for _ in range(3):  # friction and capstan depend on the bend they produce: settle the fixed point
            q = self._pull()
            xi_static = self._statics(q)
            self.bend_route = self._bend_route(xi_static)
        self.q = q
        self.xi_static = xi_static
        self.mode = torch.stack([xi_static, torch.zeros_like(xi_static)], 1)  # (B, 2, 6)
        self.creep = xi_static.clone()
        self.xi = xi_static.clone()
        self.sliding = torch.zeros(B, N_SECTIONS, dtype=torch.bool, device=self.device)
        self.motor_meas = self._quantise(motor)
        pose = self._measure(*self._true_tip(), torch.zeros(B, 6, dtype=self.dtype, device=self.device))
        self.pose_buffer = pose[:, None, :].expand(B, self.buffer_len, 6).clone()
        self.last_observation = self._observation(torch.zeros_like(motor), pose)
        return self.last_observation

    @torch.no_grad()
    def step(self, action) -> torch.Tensor:
        """Apply commanded motor velocities (B, 9) mm/s for one period dt; return the observation (B, 24).

        The action constraint is applied first (idempotent: a controller that already applied it is unchanged).
        Raises ValueError on a wrong shape or a NaN / inf entry.
        """
        a = constrain_action(check_action(action, self.batch_size, self.dtype, self.device), self.params.max_motor_speed_mm_s)
        dt = self.params.dt_s
        noise = self._noise() * self.noise_scale
        # Motors: ideal velocity sources with a speed limit and position limits.
        velocity = a.clamp(-self.params.max_motor_speed_mm_s, self.params.max_motor_speed_mm_s)
        self.motor = torch.minimum(torch.maximum(self.motor + velocity * dt, -self.limits), self.limits)
        self.walk = self.walk + noise[:, :N_TENDONS]
        # Hysteresis, capstan, statics (friction uses the previous step's bend).
        self.q = self._pull()
        self.xi_static = self._statics(self.q)
        # Backbone: under-damped mode (exact ZOH) and creep.
        self.mode = self.mode_phi @ self.mode + self.mode_gamma * self.xi_static[:, None, :]
        self.creep = self.creep_decay * self.creep + (1 - self.creep_decay) * self.xi_static
        xi_dyn = (1 - self.creep_fraction) * self.mode[:, 0] + self.creep_fraction * self.creep
        self.xi = self._stick_slip(xi_dyn)
        self.bend_route = self._bend_route(self.xi)
        # Sensing.
        motor_meas = self._quantise(self.motor)
        velocity_meas = (motor_meas - self.motor_meas) / dt
        self.motor_meas = motor_meas
        self._step += 1
        pose = self._measure(*self._true_tip(), noise[:, N_TENDONS:])
        slot = self._step % self.buffer_len
        self.pose_buffer[:, slot] = pose
        delayed_slot = (self._step - self.latency) % self.buffer_len
        delayed = self.pose_buffer[self._rows, delayed_slot]
        self.last_observation = self._observation(velocity_meas, delayed)
        return self.last_observation

    _STATE = ("motor", "walk", "play", "taut", "bend_route", "q", "xi_static", "mode", "creep", "xi", "sliding",
              "motor_meas", "pose_buffer", "last_observation")  # everything a step reads and writes, per robot
    _PER_ROBOT = ("widths", "beta", "mu", "pretension", "offsets", "creep_decay", "mode_phi", "mode_gamma", "reg_rot",
                  "reg_off", "latency", "_stream_of_robot") + _STATE  # the session's physics, then its state

    def keep_first(self, n: int) -> None:
        """Drop every robot but the first n (runs that have ended): the kept robots go on exactly as before, with
        their state, physics and noise streams. Needs one seed per robot (a shared generator's draws depend on B)."""
        if self._robot_seeds is None:
            raise ValueError("keep_first: needs one seed per robot; a shared noise generator's draws depend on B")
        if not 1 <= n <= self.batch_size:
            raise ValueError(f"keep_first: n must be in 1..{self.batch_size}, got {n}")
        if n == self.batch_size:
            return
        for name in self._PER_ROBOT:
            setattr(self, name, getattr(self, name)[:n])
        self.sessions = SessionParams(**{f.name: getattr(self.sessions, f.name)[:n]
                                         for f in dataclasses.fields(SessionParams)})
        self.seed = self._robot_seeds = self._robot_seeds[:n]
        self.batch_size, self._rows, self._inverse_cache = n, torch.arange(n, device=self.device), None

    def get_state(self) -> dict:
        """The full state (copies): every per-robot tensor a step reads or writes (hysteresis, slack set, backbone
        modes, stick state, drift walk, the sensor's latency buffer, ...), the step count and the noise generators.
        `set_state` puts it back: the robot then replays exactly what followed. For teaching, tests and the oracle
        planner; never for a deployable controller."""
        gens = [self.generator] if self._robot_seeds is None else self.generators
        return {"step": self._step, "tensors": {n: getattr(self, n).clone() for n in self._STATE},
                "generators": [g.get_state() for g in gens]}

    def set_state(self, state: dict) -> None:
        """Restore a `get_state` of this robot (same batch and seeds)."""
        gens = [self.generator] if self._robot_seeds is None else self.generators
        tensors = state["tensors"]
        if tensors["motor"].shape[0] != self.batch_size or len(state["generators"]) != len(gens):
            raise ValueError(f"set_state: a state of {tensors['motor'].shape[0]} robots and "
                             f"{len(state['generators'])} noise streams, this batch has {self.batch_size} and {len(gens)}")
        for name in self._STATE:
            setattr(self, name, tensors[name].clone())
        for g, g_state in zip(gens, state["generators"]):
            g.set_state(g_state)
        self._step, self._inverse_cache = state["step"], None

    def load_copies(self, source: "SyntheticTDCR", copies: int) -> None:
        """Make robots b * copies .. (b + 1) * copies - 1 of this batch exact copies of source's robot b, state
        and noise streams (by seed) included: what a planner refreshes its copies with at every step."""
        if self.batch_size != source.batch_size * copies or self._robot_seeds is None or source._robot_seeds is None:
            raise ValueError(f"load_copies: a batch of {source.batch_size} x {copies} robots with one seed each "
                             f"needed, this one has {self.batch_size}")
        streams = dict(zip(source._stream_seeds, source.generators))
        self.set_state({"step": source._step, "generators": [streams[s].get_state() for s in self._stream_seeds],
                        "tensors": {n: getattr(source, n).repeat_interleave(copies, 0) for n in self._STATE}})

    def replicate(self, b: int, copies: int) -> "SyntheticTDCR":
        """A new batch of `copies` exact copies of robot b: its session's physics, its current state and, for a
        robot with one seed per robot, its noise stream from here on (so each copy, given the same actions, sees
        exactly what robot b will). What an oracle plans through; the original is not touched."""
        if self._robot_seeds is None:
            raise ValueError("replicate: needs one seed per robot (a shared generator's draws depend on the batch)")
        if not 0 <= b < self.batch_size or copies < 1:
            raise ValueError(f"replicate: robot index in 0..{self.batch_size - 1} and copies >= 1 required")
        sid, seed = int(self.sessions.session_ids[b]), self._robot_seeds[b]
        twin = SyntheticTDCR(self.params, [sid] * copies, [seed] * copies, dtype=self.dtype, device=self.device)
        stream = self.generators[int(self._stream_of_robot[b])].get_state()
        twin.set_state({"step": self._step, "generators": [stream],
                        "tensors": {n: getattr(self, n)[b:b + 1].expand(copies, *getattr(self, n).shape[1:])
                                    for n in self._STATE}})
        return twin

    @property
    def robot_seeds(self) -> list | None:
        """The seed of each robot (B ints) where each has its own noise stream, else None (one for the batch)."""
        return None if self._robot_seeds is None else list(self._robot_seeds)

    def true_tip(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Noise-free, latency-free tip position (B, 3) mm and rotation (B, 3, 3) in the robot base frame."""
        return self._true_tip()

    def true_pose(self) -> torch.Tensor:
        """Noise-free, latency-free tip pose (B, 6): position mm, rotation vector rad."""
        return pose_vector(*self._true_tip())

    def state_xi(self) -> torch.Tensor:
        """A copy of the hidden configuration xi (B, 6), rad (teaching only; cheaper than `state`)."""
        return self.xi.clone()

    @property
    def state(self) -> RobotState:
        """A copy of the hidden state, for teaching and tests. Controllers must not read it."""
        c = lambda x: x.clone()  # noqa: E731
        return RobotState(
            step=self._step, motor_mm=c(self.motor), drift_mm=c(self.offsets + self.walk), play_mm=c(self.play),
            effective_pull_mm=c(self.q), taut=c(self.taut), xi_static=c(self.xi_static), mode=c(self.mode),
            creep=c(self.creep), xi=c(self.xi), sliding=c(self.sliding),
        )

    # ------------------------------------------------------------------ stages
    def _noise(self) -> torch.Tensor:
        """This step's standard normal draws (B, 15): 9 offset-walk, 3 position and 3 orientation noises."""
        draw = lambda n, g: torch.randn(n, 15, generator=g, device=self.device, dtype=torch.float32)  # noqa: E731
        if self._robot_seeds is None:
            return draw(self.batch_size, self.generator).to(self.dtype)
        streams = torch.cat([draw(1, g) for g in self.generators])  # what a lone robot of each seed draws
        return streams[self._stream_of_robot].to(self.dtype)

    def _pull(self) -> torch.Tensor:
        """Prandtl-Ishlinskii hysteresis with bend-dependent play width, then capstan loss. -> q (B, 9) mm."""
        x = (self.motor + self.offsets + self.walk)[..., None]  # (B, 9, 1)
        half_width = self.widths * (1 + self.beta * self.bend_route)[..., None]
        self.play = torch.maximum(x - half_width, torch.minimum(x + half_width, self.play))
        return (self.play @ self.weights) * torch.exp(-self.mu * self.bend_route)

    def _statics(self, q: torch.Tensor) -> torch.Tensor:
        """Slack-aware equilibrium xi* (B, 6): (I + k_t A_S^T A_S) xi = k_t A_S^T (q_S + p) on the taut set S.

        Active set: solve on the last taut set, recompute which tendons are taut, repeat until it stops changing.
        The system matrix depends only on the taut set, so its inverse is kept while the set stays the same.
        """
        pull = q + self.pretension
        taut = self.taut
        for _ in range(self.params.active_set_iterations):
            xi = (self._system_inverse(taut) @ (self.k_t * (taut.to(self.dtype) * pull) @ self.A)[..., None]).squeeze(-1)
            new_taut = pull - xi @ self.A.T > 0
            if torch.equal(new_taut, taut):  # converged: the solve used the right taut set
                break
            taut = new_taut
        self.taut = new_taut
        return xi

    def _system_inverse(self, taut: torch.Tensor) -> torch.Tensor:
        """(I + k_t A_S^T A_S)^-1 for the taut sets (B, 9), cached for the last set seen."""
        cached = self._inverse_cache
        if cached is not None and torch.equal(cached[0], taut):
            return cached[1]
        lhs = self._eye6 + self.k_t * (taut.to(self.dtype) @ self.A_outer).view(-1, 6, 6)
        inverse = torch.linalg.inv(lhs)  # symmetric positive definite, condition number below 1 + k_t |A|^2
        self._inverse_cache = (taut.clone(), inverse)
        return inverse

    def _stick_slip(self, xi_dyn: torch.Tensor) -> torch.Tensor:
        """Per section: stay until |xi_dyn - xi| exceeds the static threshold, then trail by the kinetic one."""
        if self.params.static_friction_rad == 0:
            return xi_dyn
        target, current = xi_dyn.view(-1, N_SECTIONS, 2), self.xi.view(-1, N_SECTIONS, 2)
        diff = target - current
        dist = torch.linalg.vector_norm(diff, dim=-1)
        kinetic = self.params.kinetic_friction_rad
        moving = (dist > self.params.static_friction_rad) | (self.sliding & (dist > kinetic))
        trailing = target - diff * (kinetic / dist.clamp_min(kinetic))[..., None]
        self.sliding = moving
        return torch.where(moving[..., None], trailing, current).reshape(-1, 2 * N_SECTIONS)

    def _bend_route(self, xi: torch.Tensor) -> torch.Tensor:
        """Accumulated bend angle along each tendon's route (B, 9), rad."""
        theta = torch.linalg.vector_norm(xi.view(-1, N_SECTIONS, 2), dim=-1)  # (B, 3)
        return theta @ self.route.T

    def _true_tip(self):
        """The true tip (position (B, 3) mm, rotation (B, 3, 3)): PCC with the true section lengths (and its
        sections' torsion, where the robot has one)."""
        return true_tip_kinematics(self.params, self.lengths)(self.xi)

    def _quantise(self, motor: torch.Tensor) -> torch.Tensor:
        res = self.params.encoder_resolution_mm
        return torch.round(motor / res) * res if res > 0 else motor

    def _measure(self, p, r, noise) -> torch.Tensor:
        """Mocap: registration error, then noise on the reported position and rotation vector. -> (B, 6) mm, rad.

        The orientation noise is added to the reported rotation vector (what a mocap driver streams), not
        composed on SO(3); at 0.1 deg the difference is far below the noise itself.
        """
        p_meas = (self.reg_rot @ p[..., None]).squeeze(-1) + self.reg_off
        return torch.cat([p_meas, so3.log(self.reg_rot @ r)], -1) + noise

    def _observation(self, velocity, pose) -> torch.Tensor:
        return torch.cat([self.motor_meas, velocity, pose], -1)
