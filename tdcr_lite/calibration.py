"""Calibration experiments: the measured properties that make the synthetic robot as hard as the paper's.

Each experiment drives the robot through `collect.follow_motor_path` (a motor-space servo, what an
experimenter would do), measures the noise-free tip position (mm), and returns plain numbers plus the traces
behind them for plotting. Targets (docs/robot.md; asserted in tests/test_calibration.py):

- hysteresis loop width between 5 % and 25 % of the tip travel under a slow triangular sweep;
- dominant lag time constant between 0.1 s and 1 s in a step response;
- the same motor lengths reached along two histories give tip positions at least 2 mm apart.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from .collect import follow_motor_path, minimum_jerk
from .kinematics import forward_kinematics, home_config, xi_from_angles  # noqa: F401 (home_config: re-exported)
from .robot import RobotParams, SyntheticTDCR

@dataclass
class HysteresisLoop:
    period_s: float
    sweep: np.ndarray  # (T,) sweep parameter s in [-1, 1] along the last cycle
    tip_mm: np.ndarray  # (T, 3) noise-free tip position along the last cycle
    width_mm: float  # max distance between the rising and falling branch at equal s
    travel_mm: float  # tip distance between the two ends of the sweep
    grid_s: np.ndarray  # (G,) sweep values where the branches are compared
    branch_gap_mm: np.ndarray  # (G,) distance between the rising and the falling branch at grid_s
    ratio: float = field(init=False)

    def __post_init__(self):
        self.ratio = self.width_mm / self.travel_mm


def hysteresis_loop(params: RobotParams = RobotParams(), period_s: float = 40.0, cycles: int = 2,
                    session_id: int = 0, seed: int = 0, grid: int = 201) -> HysteresisLoop:
    """Slow triangular sweep of the motor lengths l(s) = s * A_nom xi_home, s in [-1, 1], period period_s.

    Width: the largest distance between the rising and the falling branch of the last cycle at the same s.
    """
    robot = SyntheticTDCR(params, [session_id], seed)
    dt = params.dt_s
    l_home = robot.nominal.motors(torch.as_tensor(home_config())).numpy()
    n_quarter = int(round(period_s / 4 / dt))
    up = np.linspace(0, 1, n_quarter + 1)[1:]
    cycle = np.concatenate([up, 1 - 2 * np.linspace(0, 1, 2 * n_quarter + 1)[1:], -1 + up])  # 0 -> 1 -> -1 -> 0
    s = np.concatenate([[0.0], np.tile(cycle, cycles)])
    traces = follow_motor_path(robot, s[:, None] * l_home[None, :])
    tip = traces["true_pose"][0, :, :3]
    last = slice(len(s) - len(cycle) - 1, len(s))
    s_last, tip_last = s[last], tip[last]
    ds = np.diff(s_last, prepend=s_last[0])
    grid_s = np.linspace(-0.98, 0.98, grid)
    rising = np.stack([np.interp(grid_s, *_monotone(s_last[ds > 0], tip_last[ds > 0, k])) for k in range(3)], -1)
    falling = np.stack([np.interp(grid_s, *_monotone(s_last[ds < 0], tip_last[ds < 0, k])) for k in range(3)], -1)
    gap = np.linalg.norm(rising - falling, axis=-1)
    end_hi = tip_last[np.argmax(s_last)]
    end_lo = tip_last[np.argmin(s_last)]
    return HysteresisLoop(period_s, s_last, tip_last, float(gap.max()), float(np.linalg.norm(end_hi - end_lo)),
                          grid_s, gap)


def _monotone(x, y):
    order = np.argsort(x)
    return x[order], y[order]


@dataclass
class StepResponse:
    time_s: np.ndarray  # (T,) from the start of the step
    motor_progress: np.ndarray  # (T,) motor travel, 0 before the step, 1 after it
    tip_progress: np.ndarray  # (T,) tip travel projected on the final displacement, 0 -> 1 when settled
    time_constant_s: float  # best first-order lag from motor progress to tip progress
    overshoot: float  # max tip progress - 1
    tip_travel_mm: float


def step_response(params: RobotParams = RobotParams(), step_rad: float = 0.2, hold_s: float = 8.0,
                  session_id: int = 0, seed: int = 0) -> StepResponse:
    """A fast step of section 1's bend (as fast as the motors allow) from the home pose, then a hold.

    The home pose is approached from the step's direction, so the play operators are preloaded and the dead
    zone does not hide the lag. The time constant is the tau whose first-order lag y' = (u - y)/tau best maps
    the motor progress u(t) to the tip progress y(t) (least squares over the whole record).
    """
    robot = SyntheticTDCR(params, [session_id], seed)
    dt = params.dt_s
    xi_home = home_config()
    direction = np.zeros(6)
    direction[1] = 1.0  # section 1 bends further about its own plane
    motors = lambda xi: robot.nominal.motors(torch.as_tensor(xi)).numpy()  # noqa: E731
    l_pre, l_a, l_b = motors(xi_home - 2 * step_rad * direction), motors(xi_home), motors(xi_home + step_rad * direction)
    n_move = int(round(3.0 / dt))
    n_settle = int(round(6.0 / dt))
    n_step = max(1, int(math.ceil(np.abs(l_b - l_a).max() / params.max_motor_speed_mm_s / dt)))
    n_hold = int(round(hold_s / dt))
    path = np.concatenate([
        np.zeros((1, 9)), minimum_jerk(np.zeros(9), l_pre, n_move), minimum_jerk(l_pre, l_a, n_move), np.repeat(l_a[None], n_settle, 0),
        l_a + np.linspace(0, 1, n_step + 1)[1:, None] * (l_b - l_a), np.repeat(l_b[None], n_hold, 0),
    ])
    traces = follow_motor_path(robot, path)
    start = 1 + 2 * n_move + n_settle - 1  # index of the last sample before the step
    tip = traces["true_pose"][0, start:, :3]
    motor = traces["obs"][0, start:, :9]
    final = tip[-int(round(1.0 / dt)):].mean(0)
    disp = final - tip[0]
    travel = float(np.linalg.norm(disp))
    y = (tip - tip[0]) @ disp / travel**2
    m_disp = motor[-1] - motor[0]
    u = (motor - motor[0]) @ m_disp / (m_disp @ m_disp)
    taus = np.geomspace(0.01, 5.0, 400)
    errors = [np.sum((first_order_lag(u, math.exp(-dt / tau)) - y) ** 2) for tau in taus]
    return StepResponse(
        np.arange(len(y)) * dt, u, y, float(taus[int(np.argmin(errors))]), float(y.max() - 1.0), travel
    )


def first_order_lag(u: np.ndarray, decay: float) -> np.ndarray:
    """y[k] = decay * y[k-1] + (1 - decay) * u[k], y[0] = u[0]: a first-order lag sampled at dt, decay = exp(-dt/tau)."""
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(1, len(u)):
        y[k] = decay * y[k - 1] + (1 - decay) * u[k]
    return y


@dataclass
class PathDependence:
    motor_mm: np.ndarray  # (9,) the motor lengths both histories end at
    tip_a_mm: np.ndarray  # (3,) settled tip after approaching from one side
    tip_b_mm: np.ndarray  # (3,) settled tip after approaching from the other side
    distance_mm: float
    traces: tuple  # ((T, 3), (T, 3)) tip paths, for plotting


SETTLE_AVERAGE_S = 0.5  # the settled tip is the mean over the last 0.5 s of the hold (averages the slow modes' ripple)


def detour_paths(params: RobotParams = RobotParams(), detour_rad: float = 0.25, settle_s: float = 5.0) -> list:
    """The two planned motor paths of the path-dependence experiment, each (T + 1, 9) mm from zero: a 3 s
    minimum-jerk move to a detour on one side of section 1's bend (+-detour_rad on its second bend coordinate),
    3 s to the home motor lengths, then a hold of settle_s."""
    nominal = params.nominal_model()
    xi_home = home_config()
    l_home = nominal.motors(torch.as_tensor(xi_home)).numpy()
    n = int(round(3.0 / params.dt_s))
    paths = []
    for sign in (1.0, -1.0):
        detour = xi_home.copy()
        detour[1] += sign * detour_rad
        l_detour = nominal.motors(torch.as_tensor(detour)).numpy()
        paths.append(np.concatenate([np.zeros((1, 9)), minimum_jerk(np.zeros(9), l_detour, n),
                                     minimum_jerk(l_detour, l_home, n), np.repeat(l_home[None], int(round(settle_s / params.dt_s)), 0)]))
    return paths


def settled_tip(tips_mm: np.ndarray, dt_s: float) -> np.ndarray:
    """The settled tip (..., 3) mm of a tip path (..., T, 3): its mean over the last SETTLE_AVERAGE_S."""
    return np.asarray(tips_mm)[..., -int(round(SETTLE_AVERAGE_S / dt_s)):, :].mean(-2)


def path_dependence(params: RobotParams = RobotParams(), detour_rad: float = 0.25, settle_s: float = 5.0,
                    session_id: int = 0, seed: int = 0) -> PathDependence:
    """Reach the home motor lengths twice, once from a detour on each side of section 1's bend (`detour_paths`),
    then settle.

    Both runs use the same session and noise sequence; only the history differs.
    """
    tips, traces = [], []
    paths = detour_paths(params, detour_rad, settle_s)
    for path in paths:
        tr = follow_motor_path(SyntheticTDCR(params, [session_id], seed), path)
        tips.append(settled_tip(tr["true_pose"][0, :, :3], params.dt_s))
        traces.append(tr["true_pose"][0, :, :3])
    return PathDependence(paths[0][-1], tips[0], tips[1], float(np.linalg.norm(tips[0] - tips[1])), tuple(traces))


def session_drift(params: RobotParams = RobotParams(), n_sessions: int = 8, seed: int = 0) -> dict:
    """The same motor lengths (home) on n_sessions sessions: where does the tip end up? Returns tips (n, 3) mm and
    their spread (rms distance to the mean, mm)."""
    robot = SyntheticTDCR(params, range(n_sessions), seed)
    l_home = robot.nominal.motors(torch.as_tensor(home_config())).numpy()
    n = int(round(3.0 / params.dt_s))
    path = np.concatenate([np.zeros((1, 9)), minimum_jerk(np.zeros(9), l_home, n), np.repeat(l_home[None], n, 0)])
    tips = follow_motor_path(robot, path)["true_pose"][:, -1, :3]
    spread = float(np.sqrt(((tips - tips.mean(0)) ** 2).sum(-1).mean()))
    return {"tips_mm": tips, "spread_mm": spread}


def workspace_points(params: RobotParams = RobotParams(), n: int = 4000, theta_limit_rad: float = 1.0,
                     seed: int = 0) -> np.ndarray:
    """Tip positions (n, 3) mm of the nominal robot over random configurations with theta_k <= theta_limit_rad."""
    rng = np.random.default_rng(seed)
    theta = theta_limit_rad * np.sqrt(rng.uniform(0, 1, (n, 3)))
    phi = rng.uniform(0, 2 * math.pi, (n, 3))
    xi = xi_from_angles(theta, phi)
    nominal = params.nominal_model()
    return forward_kinematics(xi, nominal.lengths_mm)[0].numpy()
