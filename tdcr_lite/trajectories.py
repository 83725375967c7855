"""Evaluation references: the letters R, O, B, T and a straight line, and any user-given reference.

Letters are stroke polylines about 120 mm tall and 80 mm wide (the line is 150 mm), corners rounded, resampled at
constant speed (23, 38, 58 mm/s -> 0.46, 0.76, 1.16 mm per 20 ms step), drawn in the plane tangent to the
workspace dome at the home tip. The orientation reference is reachable by construction: a smooth regularised
inverse kinematics of the nominal model along the path,

    xi_k = argmin |p(xi) - p*_k|^2 + w_smooth |xi - xi_{k-1}|^2 + w_home |xi - xi_home|^2   (Gauss-Newton, warm-started)

and R*_k = R(xi_k). A reference is an array (T, 6): position (mm) and rotation vector (rad).

References are planned on the nominal model, as a real robot's would be; `true_reach_error` measures how closely
the true robot, with its own geometry, can reach them. Controllers never see the model behind a reference, only
its poses.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch.func import jacrev, vmap

from .kinematics import forward_kinematics, home_config, pose_vector
from .robot import RobotParams

SPEEDS_MM_S = (23.0, 38.0, 58.0)
LETTERS = ("R", "O", "B", "T", "line")


def path_kinematics(params: RobotParams):
    """The kinematics a reference is solved on, the nominal model's: xi (..., 6) rad -> (position (..., 3) mm,
    rotation (..., 3, 3))."""
    lengths = params.nominal_model().lengths_mm
    return lambda xi: forward_kinematics(xi, lengths)


def true_robot_kinematics(params: RobotParams):
    """The true robot's kinematics (its own section lengths): xi (..., 6) rad -> (position mm, rotation)."""
    lengths = params.true_geometry().lengths()
    return lambda xi: forward_kinematics(xi, lengths)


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


def solve_path_ik(points_mm: np.ndarray, params: RobotParams = RobotParams(), w_smooth: float = 10.0,
                  w_home: float = 0.01, iterations: int = 4, xi_start=None, kinematics=None, step_tol_rad: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Regularised, warm-started Gauss-Newton IK along points (T, 3) mm, or a batch of paths (B, T, 3) solved
    together, on the nominal model (or on kinematics: xi -> (position, rotation)), starting from xi_start (6,)
    or (B, 6) rad (default: the home configuration): the smoothing term ties each point's solution to the
    previous one, and the first point's to xi_start. With step_tol_rad, a point's iterations stop early once
    every path's Gauss-Newton step is smaller than that (rad).

    Returns the configurations (T, 6) rad and the position residuals (T,) mm ((B, T, 6) and (B, T) for a batch).
    """
    kin = kinematics or path_kinematics(params)
    fk = lambda x: kin(x)[0]  # noqa: E731
    jac = vmap(jacrev(fk))
    points = torch.as_tensor(np.asarray(points_mm), dtype=torch.float64)
    single = points.ndim == 2
    points = points[None] if single else points
    batch = points.shape[0]
    xi_home = torch.as_tensor(home_config())
    start = xi_home if xi_start is None else torch.as_tensor(np.asarray(xi_start), dtype=torch.float64)
    xi = start.expand(batch, 6).clone()
    eye = torch.eye(6, dtype=torch.float64)
    out, resid = [], []
    for k in range(points.shape[1]):
        p_star, prev = points[:, k], xi.clone()
        for _ in range(iterations):
            j = jac(xi)  # (B, 3, 6)
            r = fk(xi) - p_star
            lhs = j.transpose(1, 2) @ j + (w_smooth + w_home) * eye
            rhs = (j.transpose(1, 2) @ r[..., None])[..., 0] + w_smooth * (xi - prev) + w_home * (xi - xi_home)
            step = torch.linalg.solve(lhs, rhs)
            xi = xi - step
            if step_tol_rad is not None and float(step.abs().max()) < step_tol_rad:
                break
        out.append(xi.clone())
        resid.append((fk(xi) - p_star).norm(dim=-1))
    xi_all, resid_all = torch.stack(out, 1).numpy(), torch.stack(resid, 1).numpy()
    return (xi_all[0], resid_all[0]) if single else (xi_all, resid_all)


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
    return _to_3d(_plane_path(name, step_mm), params)


@functools.lru_cache(maxsize=32)
def _letter_ik(name: str, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Configurations (N, 6) rad along the letter every IK_SPACING_MM of arc length, and the 2-D path (N, 2)."""
    plane2d = _plane_path(name, IK_SPACING_MM)
    xi, _ = solve_path_ik(_to_3d(plane2d, params), params)
    return xi, plane2d


def letter_grid(name: str, params: RobotParams = RobotParams()) -> tuple[np.ndarray, np.ndarray]:
    """A letter as the IK solves it, every IK_SPACING_MM of arc length: its points (N, 3) mm in the drawing plane
    and the nominal model's configurations (N, 6) rad there."""
    xi, plane2d = _letter_ik(name, params)
    return _to_3d(plane2d, params), xi


def _to_3d(plane2d: np.ndarray, params: RobotParams) -> np.ndarray:
    origin, u, w = drawing_plane(params)
    return origin + plane2d[:, :1] * u + plane2d[:, 1:] * w


def letter(name: str, speed_mm_s: float, params: RobotParams = RobotParams()) -> Reference:
    """A test letter (or 'line', or the tuning 'figure8') at a tip speed, in the drawing plane; its orientation
    from the nominal model's IK (see the module docstring)."""
    if speed_mm_s <= 0:
        raise ValueError(f"speed_mm_s must be positive, got {speed_mm_s}")
    step = speed_mm_s * params.dt_s
    plane2d = _plane_path(name, step)
    xi_grid, _ = _letter_ik(name, params)
    s = np.arange(len(plane2d)) * step / IK_SPACING_MM  # arc length in grid units
    grid = np.arange(len(xi_grid))
    xi = np.stack([np.interp(s, grid, xi_grid[:, k]) for k in range(6)], -1)
    points = _to_3d(plane2d, params)
    _, rot = path_kinematics(params)(torch.as_tensor(xi))
    poses = pose_vector(torch.as_tensor(points), rot).numpy()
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


FIRST_POINT_SOLVES = 10  # damped solves of a reference's first point before the path (each ends where the next starts)
CHECK_STEP_TOL_RAD = 1e-7  # the check's IK stops iterating a point once its step is below this (far below 0.01 mm)


def check_reference(poses, params: RobotParams = RobotParams(), tolerance_mm: float = 2.0,
                    theta_limit_rad: float = 1.0, name: str = "reference") -> np.ndarray:
    """Validate a user reference (T, 6) mm and rad; reject it, with the first offending step, if it leaves the
    reachable workspace (the nominal IK misses a point by more than tolerance_mm, or needs a bend above
    theta_limit_rad) or is not finite. Returns it as float64. `check_references` checks several at once."""
    return check_references([poses], params, tolerance_mm, theta_limit_rad, [name])[0]


# What a reference may hold, checked before anything is computed from it:
MAX_REFERENCE_STEPS = 5000  # 100 s at 50 Hz: the longest letter (B) at the slowest speed the CLI takes (5 mm/s)
MAX_REFERENCE_FILE_BYTES = 10 * 2**20  # a .csv of 5000 rows is about 0.4 MB
MAX_STEP_MM = 5.0  # tip travel in one 20 ms step: the motors at full speed move the tip by up to 3.1 mm (sampled
#   over the workspace with the nominal model), the letters by 1.16 mm at 58 mm/s
MAX_ROTATION_RAD = math.pi  # a rotation vector's length: every orientation has one of at most pi


def _valid_shape(poses, name: str) -> np.ndarray:
    """poses as a float64 (T, 6) array, or ValueError naming the check that failed and the step."""
    raw = np.asarray(poses)
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers, got an array of dtype {raw.dtype}")
    poses = raw.astype(np.float64)
    if poses.ndim != 2 or poses.shape[1] != 6 or len(poses) < 2:
        raise ValueError(f"{name}: expected an array (T, 6) with T >= 2 (position mm, rotation vector rad), got {poses.shape}")
    if len(poses) > MAX_REFERENCE_STEPS:
        raise ValueError(f"{name}: {len(poses)} steps; at most {MAX_REFERENCE_STEPS} (100 s at 50 Hz) are taken")
    bad = ~np.isfinite(poses).all(1)
    if bad.any():
        raise ValueError(f"{name}: NaN or inf at step {int(np.argmax(bad))}")
    turn = np.linalg.norm(poses[:, 3:], axis=1) > MAX_ROTATION_RAD + 1e-9
    if turn.any():
        k = int(np.argmax(turn))
        raise ValueError(f"{name}: step {k}: rotation vector of {np.linalg.norm(poses[k, 3:]):.3g} rad; expected at "
                         f"most pi (rx, ry, rz in rad)")
    jump = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    if (jump > MAX_STEP_MM).any():
        k = int(np.argmax(jump > MAX_STEP_MM)) + 1
        raise ValueError(f"{name}: step {k} moves the tip {jump[k - 1]:.1f} mm in one 20 ms step; the robot moves "
                         f"at most about 3 mm (limit {MAX_STEP_MM:g} mm)")
    return poses


def check_references(references: list, params: RobotParams = RobotParams(), tolerance_mm: float = 2.0,
                     theta_limit_rad: float = 1.0, names=None) -> list:
    """`check_reference` for several references (T_b, 6) at once: one batched IK over all of them (each padded
    with its last point). names: one per reference, for the messages. Returns them as float64 arrays."""
    names = list(names) if names is not None else [f"reference {k}" for k in range(len(references))]
    checked = [_valid_shape(p, n) for p, n in zip(references, names)]
    t_max = max(len(p) for p in checked)
    points = np.stack([np.concatenate([p[:, :3], np.repeat(p[-1:, :3], t_max - len(p), 0)]) for p in checked])
    # Reach the first point before following the path: repeated, the smoothing term only damps each step (a
    # reference may start far from home, where one warm-started solve from home stops short of it).
    first, _ = solve_path_ik(np.repeat(points[:, :1], FIRST_POINT_SOLVES, 1), params, w_smooth=1.0, w_home=0.0,
                             iterations=8, step_tol_rad=CHECK_STEP_TOL_RAD)
    xi, resid = solve_path_ik(points, params, w_smooth=1.0, w_home=0.0, iterations=8, xi_start=first[:, -1],
                              step_tol_rad=CHECK_STEP_TOL_RAD)
    theta = np.linalg.norm(xi.reshape(*xi.shape[:2], 3, 2), axis=-1).max(-1)
    for b, (poses, name) in enumerate(zip(checked, names)):
        n = len(poses)
        outside = (resid[b, :n] > tolerance_mm) | (theta[b, :n] > theta_limit_rad)
        if outside.any():
            k = int(np.argmax(outside))
            raise ValueError(f"{name}: step {k} at {poses[k, :3].round(1).tolist()} mm is outside the reachable "
                             f"workspace (IK misses it by {resid[b, k]:.1f} mm, bend {theta[b, k]:.2f} rad; limits "
                             f"{tolerance_mm} mm, {theta_limit_rad} rad)")
    return checked


def true_reach_error(poses, params: RobotParams = RobotParams(), orientation_weight_mm_per_rad: float = 100.0,
                     rounds: int = 5, kinematics=None) -> tuple[np.ndarray, np.ndarray]:
    """How closely the *true* robot (its own geometry) can reach each pose (T, 6) mm and rad: min over xi of
    |p(xi) - p*|^2 + w^2 |Log(R*^T R(xi))|^2 per pose, by L-BFGS from straight. References are made on the nominal
    model; this is the floor no controller can beat on the robot. kinematics: another robot's xi -> (position,
    rotation) instead (default `true_robot_kinematics(params)`). Returns the residual position (T,) mm and
    orientation (T,) deg errors."""
    from . import so3

    target = torch.as_tensor(np.asarray(poses, dtype=np.float64))
    target_r = so3.exp(target[:, 3:])
    kin = kinematics or true_robot_kinematics(params)
    xi = torch.zeros(len(target), 6, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([xi], max_iter=500, line_search_fn="strong_wolfe")

    def residual():
        p, r = kin(xi)
        return p - target[:, :3], so3.log(target_r.transpose(-1, -2) @ r)

    def closure():
        opt.zero_grad()
        dp, dr = residual()
        loss = (dp**2).sum() + orientation_weight_mm_per_rad**2 * (dr**2).sum()
        loss.backward()
        return loss

    for _ in range(rounds):
        opt.step(closure)
    with torch.no_grad():
        dp, dr = residual()
    return dp.norm(dim=-1).numpy(), torch.rad2deg(dr.norm(dim=-1)).numpy()


def load_reference(path) -> np.ndarray:
    """Read a user reference from .npy or .csv (T rows of x, y, z mm, rx, ry, rz rad, one row per 20 ms step; a
    header line allowed) and check it (`check_reference`). Errors name the file and, for a CSV, the line."""
    return check_reference(read_reference(path), name=str(path))


def read_reference(path) -> np.ndarray:
    """`load_reference` without the workspace check (`check_references` checks several files at once)."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: reference file not found")
    if path.stat().st_size > MAX_REFERENCE_FILE_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size / 2**20:.1f} MB; a reference file of at most "
                         f"{MAX_REFERENCE_STEPS} steps is far smaller (limit {MAX_REFERENCE_FILE_BYTES / 2**20:g} MB)")
    if path.suffix == ".npy":
        try:
            header = np.load(path, allow_pickle=False, mmap_mode="r")  # the header only, nothing allocated
        except (OSError, EOFError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable .npy array ({type(exc).__name__}: {exc})") from exc
        if header.ndim >= 1 and header.shape[0] > MAX_REFERENCE_STEPS:
            raise ValueError(f"{path}: {header.shape[0]} steps; at most {MAX_REFERENCE_STEPS} (100 s at 50 Hz) are "
                             "taken")
        arr = np.array(header)
    elif path.suffix == ".csv":
        arr = _read_csv(path)
    else:
        raise ValueError(f"{path}: expected a .npy or .csv reference file")
    if np.size(arr) == 0:
        raise ValueError(f"{path}: the reference file is empty (no rows)")
    return _valid_shape(arr, str(path))


def _read_csv(path) -> np.ndarray:
    """Rows of 6 comma-separated numbers; a first line that is not numbers is a header."""
    rows = []
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: unreadable text file ({type(exc).__name__})") from exc
    for number, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not rows and number == 1:
                continue  # a header
            raise ValueError(f"{path}: line {number}: expected 6 numbers (x, y, z mm, rx, ry, rz rad), got "
                             f"{line.strip()[:60]!r}") from None
        if len(values) != 6:
            raise ValueError(f"{path}: line {number}: expected 6 numbers (x, y, z mm, rx, ry, rz rad), got "
                             f"{len(values)}")
        rows.append(values)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 6)
