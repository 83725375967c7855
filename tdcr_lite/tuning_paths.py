"""The tuning set: the paths a choice is tuned on, never a test path.

The figure eight (`trajectories.letter("figure8", ...)`) is smooth; the test letters have corners and straight
sides, where the policies fall behind the Jacobian (`research/tuning_shapes.py`). So the tuning set adds two shapes
with corners and straight sides, a square and a triangle (`SHAPES`, corners rounded over 4 mm as the letters'),
chosen by rules written here before anything was tuned on them:

- placed in the drawing plane with their centre at OFFSETS_MM from the home tip: the first offset on a 10 mm grid,
  nearest the home tip first (`place`), that keeps every point within `test_paths.REACH_LIMIT_MM` of the home
  tip, is reachable by the letters' check, and does not run along a test path: no stretch of
  `test_paths.EXCLUSION_RUN_MM` within `test_paths.EXCLUSION_MM` of a letter or a path of the held-out family
  (`test_paths.clear`, the family's own rule);
- each starts at its first corner (the square's top left, the triangle's apex) and runs clockwise.

`references(speed)` is the whole set at one speed; `TUNING_SET` names it. The set is not kept out of the data:
tuning on paths the data cover is no test.
"""
from __future__ import annotations

import math

import numpy as np

from .collect import dome_depth_mm
from .robot import RobotParams
from .test_paths import REACH_LIMIT_MM, clear, plane_reference, reachable, to_3d
from .trajectories import Reference, letter, resample

SQUARE_SIDE_MM = 60.0
TRIANGLE_SIDE_MM = 70.0
_H = TRIANGLE_SIDE_MM * math.sqrt(3) / 2
SHAPES = {  # name -> polyline (N, 2) mm centred on 0, u right, w up, clockwise from its first corner
    "square": np.array([[-1, 1], [1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=np.float64) * SQUARE_SIDE_MM / 2,
    "triangle": np.array([[0, 2 * _H / 3], [TRIANGLE_SIDE_MM / 2, -_H / 3], [-TRIANGLE_SIDE_MM / 2, -_H / 3],
                          [0, 2 * _H / 3]], dtype=np.float64),
}
OFFSETS_MM = {"square": (0.0, -10.0), "triangle": (0.0, -10.0)}  # what `place` finds (tested)
TUNING_SET = ("figure8",) + tuple(SHAPES)
GRID_MM = 10.0
GRID_LIMIT_MM = 50.0  # offsets tried: every grid point within this of the home tip in u and in w


def placed(name: str, offset_mm=None) -> np.ndarray:
    """A shape of SHAPES at its offset (default OFFSETS_MM): (N, 2) mm in the drawing plane, from the home tip."""
    if name not in SHAPES:
        raise ValueError(f"unknown tuning shape {name!r}; expected one of {sorted(SHAPES)}")
    return SHAPES[name] + np.asarray(OFFSETS_MM[name] if offset_mm is None else offset_mm, dtype=np.float64)


def _depth(plane2d: np.ndarray, params: RobotParams) -> float:
    return dome_depth_mm(to_3d(plane2d, params), params)


def place(name: str, test_paths_mm: list, params: RobotParams = RobotParams()) -> tuple:
    """The offset (u, w) mm the rules give a shape: the first grid offset, nearest the home tip first (ties in
    (u, w) order), that keeps the rules of the module docstring. test_paths_mm: every test path as (M, 3) mm
    points (the letters and the held-out family). RuntimeError when none does."""
    n = int(GRID_LIMIT_MM / GRID_MM)
    offsets = sorted(((GRID_MM * i, GRID_MM * j) for i in range(-n, n + 1) for j in range(-n, n + 1)),
                     key=lambda o: (math.hypot(*o), o))
    for offset in offsets:
        plane2d = placed(name, offset)
        if np.linalg.norm(plane2d, axis=1).max() > REACH_LIMIT_MM:
            continue
        depth = _depth(plane2d, params)
        if clear(to_3d(resample(plane2d, 1.0), params, depth), test_paths_mm, []) and \
                reachable(plane2d, depth, params):
            return offset
    raise RuntimeError(f"tuning shape {name}: no offset within {GRID_LIMIT_MM} mm keeps clear of the test paths")


def reference(name: str, speed_mm_s: float, params: RobotParams = RobotParams()) -> Reference:
    """One path of the tuning set at a tip speed (mm/s): the figure eight as `trajectories.letter` makes it, a
    shape of SHAPES as the held-out family's paths are made (`test_paths.plane_reference`)."""
    if name == "figure8":
        return letter(name, speed_mm_s, params)
    plane2d = placed(name)
    return plane_reference(plane2d, _depth(plane2d, params), name, speed_mm_s, params)


def references(speed_mm_s: float, params: RobotParams = RobotParams()) -> list:
    """The tuning set at one tip speed (mm/s), in TUNING_SET's order."""
    return [reference(name, speed_mm_s, params) for name in TUNING_SET]
