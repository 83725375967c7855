"""References a user brings: read from .npy or .csv, checked before anything is computed from them (shape,
finiteness, step size, the reachable workspace), and turned into References the evaluation runs.

A reference is an array (T, 6): position (mm) and rotation vector (rad), one row per 20 ms step.
"""
from __future__ import annotations

import math

import numpy as np

from .path_ik import solve_path_ik
from .robot import RobotParams
from .trajectories import Reference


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


def references_from_files(paths, params: RobotParams = RobotParams()) -> list:
    """Reference files (`read_reference`), checked together (`check_references`), as References: each with the
    nominal model's IK of its first point from home, where the robot is pre-positioned as for a letter. A file
    states poses, not a speed: speed_mm_s is NaN."""
    names = [str(p) for p in paths]
    poses = check_references([read_reference(p) for p in paths], params, names=names)
    xi0, _ = solve_path_ik(np.stack([p[:1, :3] for p in poses]), params)
    return [Reference(n, float("nan"), p, x) for n, p, x in zip(names, poses, xi0)]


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
