"""Evaluation references: the letters R, O, B, T, a straight line and the tuning figure eight.

Letters are stroke polylines about 120 mm tall and 80 mm wide (the line is 150 mm), corners rounded, resampled at
constant speed (23, 38, 58 mm/s -> 0.46, 0.76, 1.16 mm per 20 ms step), drawn in the plane tangent to the
workspace dome at the home tip. Their orientations come from the nominal model's regularised IK along the path
(`path_ik`), so they are reachable by construction. A reference is an array (T, 6): position (mm) and rotation
vector (rad); controllers never see the model behind it, only its poses. References from files: `reference_files`.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch

from .kinematics import forward_kinematics, home_config, pose_vector
from .path_ik import path_kinematics, solve_path_ik
from .robot import RobotParams

SPEEDS_MM_S = (23.0, 38.0, 58.0)
LETTERS = ("R", "O", "B", "T", "line")


def _arc(cx, cy, rx, ry, a0, a1, n=40):
    a = np.linspace(a0, a1, n)
    return np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a)], -1)


def letter_strokes(name: str) -> np.ndarray:
    """The letter as one continuous 2-D polyline (N, 2) mm in its own plane (u right, w up), before rounding."""
    h = 120.0
    if name == "O":
        return _arc(0, h / 2, 40, 60, math.pi / 2, math.pi / 2 + 2 * math.pi, 120)
    if name == "R":
        stem = np.array([[0, 0], [0, h]])
        bowl = np.concatenate([[[0, h]], _arc(30, 90, 35, 30, math.pi / 2, -math.pi / 2, 40)[1:], [[0, 60]]])
        leg = np.array([[0, 60], [25, 60], [70, 0]])
        return np.concatenate([stem, bowl[1:], leg[1:]]) - [35, 0]
    if name == "B":
        stem = np.array([[0, 0], [0, h]])
        top = np.concatenate([_arc(25, 90, 40, 30, math.pi / 2, -math.pi / 2, 40), [[0, 60]]])
        bottom = np.concatenate([[[25, 60]], _arc(30, 30, 50, 30, math.pi / 2, -math.pi / 2, 40), [[0, 0]]])
        return np.concatenate([stem, [[25, h]], top, bottom]) - [40, 0]
    if name == "T":
        return np.array([[-40, h], [40, h], [0, h], [0, 0]])
    if name == "line":
        return np.array([[-75.0, 60.0], [75.0, 60.0]])
    if name == "figure8":  # the tuning trajectory of the Jacobian baseline (not a test letter)
        a = np.linspace(0, 2 * math.pi, 200)
        return np.stack([45 * np.sin(a), 60 + 50 * np.sin(a) * np.cos(a)], -1)
    raise ValueError(f"unknown letter {name!r}; expected one of {LETTERS + ('figure8',)}")


def resample(points: np.ndarray, step_mm: float, fillet_mm: float = 4.0) -> np.ndarray:
    """Constant arc-length samples every step_mm along the polyline, corners rounded over about fillet_mm."""
    pts = np.asarray(points, dtype=np.float64)
    fine = 0.1  # mm, a dense resampling first
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    grid = np.arange(0, s[-1] + 1e-9, fine)
    dense = np.stack([np.interp(grid, s, pts[:, k]) for k in range(pts.shape[1])], -1)
    k = max(1, int(round(fillet_mm / fine)))
    if len(dense) > 2 * k + 1:  # moving average rounds the corners; the ends are kept in place
        padded = np.concatenate([np.repeat(dense[:1], k, 0), dense, np.repeat(dense[-1:], k, 0)])
        kernel = np.ones(2 * k + 1) / (2 * k + 1)
        dense = np.stack([np.convolve(padded[:, d], kernel, mode="valid") for d in range(pts.shape[1])], -1)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    grid = np.arange(0, s[-1] + 1e-9, step_mm)
    return np.stack([np.interp(grid, s, dense[:, d]) for d in range(dense.shape[1])], -1)


def drawing_plane(params: RobotParams = RobotParams()):
    """Origin (home tip) and the in-plane axes u (horizontal), w (towards +z), mm, of the tangent plane."""
    nominal = params.nominal_model()
    p_home = forward_kinematics(torch.as_tensor(home_config()), nominal.lengths_mm)[0].numpy()
    n = p_home / np.linalg.norm(p_home)
    u = np.cross([0.0, 0.0, 1.0], n)
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    return p_home, u, w


@dataclass
class Reference:
    name: str
    speed_mm_s: float
    poses: np.ndarray  # (T, 6): position mm, rotation vector rad
    config: np.ndarray  # (T, 6) the configuration xi (rad) of the IK model behind it; at least its first row, from
    #   which evaluation pre-positions the robot (a user reference: (1, 6), the IK of its first point)


def reference_from_positions(points_mm: np.ndarray, name: str, speed_mm_s: float,
                             params: RobotParams = RobotParams()) -> Reference:
    """A 6-DOF reference from a position path: positions as given, orientations from the regularised IK."""
    xi, _ = solve_path_ik(points_mm, params)
    _, rot = path_kinematics(params)(torch.as_tensor(xi))
    poses = pose_vector(torch.as_tensor(points_mm, dtype=torch.float64), rot).numpy()
    return Reference(name, speed_mm_s, poses, xi)


IK_SPACING_MM = 1.0  # the IK is solved once per letter on this arc-length grid, then interpolated per speed


def _plane_path(name: str, step_mm: float) -> np.ndarray:
    """The letter resampled every step_mm in its plane, centred on the home tip: (N, 2) mm."""
    return resample(letter_strokes(name), step_mm) - [0.0, 60.0]


def letter_points(name: str, step_mm: float, params: RobotParams = RobotParams()) -> np.ndarray:
    """A letter (or 'line', 'figure8') placed in the drawing plane as for evaluation, every step_mm: (N, 3) mm."""
    return to_3d(_plane_path(name, step_mm), params)


@functools.lru_cache(maxsize=32)
def _letter_ik(name: str, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Configurations (N, 6) rad along the letter every IK_SPACING_MM of arc length, and the 2-D path (N, 2)."""
    plane2d = _plane_path(name, IK_SPACING_MM)
    xi, _ = solve_path_ik(to_3d(plane2d, params), params)
    return xi, plane2d


def letter_grid(name: str, params: RobotParams = RobotParams()) -> tuple[np.ndarray, np.ndarray]:
    """A letter as the IK solves it, every IK_SPACING_MM of arc length: its points (N, 3) mm in the drawing plane
    and the nominal model's configurations (N, 6) rad there."""
    xi, plane2d = _letter_ik(name, params)
    return to_3d(plane2d, params), xi


def to_3d(plane2d: np.ndarray, params: RobotParams = RobotParams(), depth_mm: float = 0.0) -> np.ndarray:
    """A polyline (N, 2) mm in the drawing plane, moved depth_mm inwards along its normal: (N, 3) mm. Every path of
    the package (the letters, the held-out family, the tuning shapes) goes into space through it."""
    origin, u, w = drawing_plane(params)
    points = origin + plane2d[:, :1] * u + plane2d[:, 1:] * w
    return points - depth_mm * np.cross(u, w) if depth_mm else points  # in the plane: its points, bit for bit


def letter(name: str, speed_mm_s: float, params: RobotParams = RobotParams()) -> Reference:
    """A test letter (or 'line', or the tuning 'figure8') at a tip speed, in the drawing plane; its orientation
    from the nominal model's IK (see the module docstring)."""
    if speed_mm_s <= 0:
        raise ValueError(f"speed_mm_s must be positive, got {speed_mm_s}")
    step = speed_mm_s * params.dt_s
    plane2d = _plane_path(name, step)
    return on_ik_grid(name, speed_mm_s, to_3d(plane2d, params), _letter_ik(name, params)[0], IK_SPACING_MM, params)


def on_ik_grid(name: str, speed_mm_s: float, points_mm: np.ndarray, xi_grid: np.ndarray, spacing_mm: float,
               params: RobotParams = RobotParams()) -> Reference:
    """A reference through points (T, 3) mm spaced one step of speed_mm_s apart along a path whose nominal IK was
    solved every spacing_mm of arc length (xi_grid (N, 6) rad): the configurations interpolated to the points,
    the orientations from them."""
    step = speed_mm_s * params.dt_s
    s = np.arange(len(points_mm)) * step / spacing_mm  # arc length in grid units
    grid = np.arange(len(xi_grid))
    xi = np.stack([np.interp(s, grid, xi_grid[:, k]) for k in range(6)], -1)
    _, rot = path_kinematics(params)(torch.as_tensor(xi))
    poses = pose_vector(torch.as_tensor(points_mm), rot).numpy()
    return Reference(name, speed_mm_s, poses, xi)


def setpoint_step(step_mm=(15.0, 0.0, 0.0), step_at_s: float = 1.0, duration_s: float = 10.0, start: str = "O",
                  params: RobotParams = RobotParams()) -> Reference:
    """A setpoint-regulation reference (T, 6): hold the first pose of letter `start`, then at step_at_s (s) move
    the target position by step_mm (3,) mm (world frame) and hold it until duration_s (s). Both orientations come
    from the same regularised IK as the letters, so the step is reachable. The reference stands still after the
    step: a controller that keeps the tip moving there oscillates by itself (`paper.setpoint.setpoint_hold`).
    speed_mm_s is reported as 0."""
    step_mm = np.asarray(step_mm, dtype=np.float64)
    if step_mm.shape != (3,) or not np.isfinite(step_mm).all():
        raise ValueError(f"setpoint_step: step_mm must be 3 finite numbers (mm), got {step_mm.tolist()}")
    n, n_before = int(round(duration_s / params.dt_s)), int(round(step_at_s / params.dt_s))
    if not 0 < n_before < n:
        raise ValueError(f"setpoint_step: need 0 < step_at_s < duration_s, got {step_at_s} and {duration_s} s")
    p0 = letter(start, SPEEDS_MM_S[0], params).poses[0, :3]
    two = reference_from_positions(np.stack([p0, p0 + step_mm]), f"step {start}", 1.0, params)
    after = (np.arange(n) >= n_before).astype(int)
    return Reference(f"step from {start}", 0.0, two.poses[after], two.config[after])


def test_references(params: RobotParams = RobotParams()) -> list:
    """The 15 trajectory-speed pairs of Table I."""
    return [letter(n, v, params) for v in SPEEDS_MM_S for n in LETTERS]


