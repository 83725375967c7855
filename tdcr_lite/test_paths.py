"""A held-out test family beyond the five letters: other letters and digits, polygons, spirals and smooth random
strokes, placed across the drawing plane.

Table I's five paths are few, and two of them (R and B) start far from home, so one kind of difficulty can carry a
comparison. This family is fixed by FAMILY_SEED and chosen by rules written here before any controller ran on it:

- SHAPES: 8 glyphs (letters L, N, Z, M, V and digits 7, 2, S-like 5), 4 polygons, 3 spirals and 6 random strokes,
  each scaled to fit the letters' box (at most 80 mm wide and 120 mm tall, `BOX_MM`);
- the start points' distances from the home tip are spread evenly from 0 to `REACH_FACTOR` x the letters'
  largest (each path gets one, in a seeded order, and a seeded direction in the plane);
- every path passes the letters' checks: reachable by the nominal IK at every point (`reference_files`), and
  placed like a letter in the drawing plane;
- none runs along the letters or the tuning figure eight: no stretch of `EXCLUSION_RUN_MM` of it within
  `EXCLUSION_MM` of one of them (`collect.longest_run_near`, the rule the data collection keeps clear of them with);
- none is a copy of a path of the data: no session's commanded reference path stays within `EXCLUSION_MM` of it
  for more than `DATA_FRACTION` of its length. (The data cover the plane densely, 40 sessions of 30 s: every
  path runs near some logged path for 30-100 mm here and there, as any letter would without the collection's
  exclusion, so the rule for the data is a share of the length);
- a placement that fails a check is drawn again (a new direction, then a start distance nearer the shape's own);
- nothing is ever tuned on it.

`family(dataset)` returns the placed paths (2-D polylines in the plane, mm, centred on the home tip like the
letters); `references(family, speed)` makes them references at a tip speed, as `trajectories.letter` does.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .collect import EXCLUDED_PATHS, dome_depth_mm, longest_run_near
from .path_ik import solve_path_ik
from .reference_files import check_reference
from .robot import RobotParams
from .trajectories import (LETTERS, SPEEDS_MM_S, Reference, letter_points, letter_strokes, on_ik_grid,
                           resample, to_3d)

FAMILY_SEED = 0
BOX_MM = (80.0, 120.0)  # the letters' box (width, height), mm
REACH_FACTOR = 1.3  # the start distances span 0 .. this x the letters' largest
EXCLUSION_MM = 5.0  # as the data collection's exclusion of the test paths
EXCLUSION_RUN_MM = 30.0
DATA_FRACTION = 1 / 3  # of a path's length, at most, within EXCLUSION_MM of any one data session's path
IK_SPACING_MM = 1.0  # the IK is solved on this arc-length grid, then interpolated per speed (as for the letters)
MAX_TRIES = 40  # placements drawn per path at one start distance
MAX_ROUNDS = 12  # start distances tried per path, each a quarter of the way nearer the shape centred on home
CENTRE_LIMIT_MM = 50.0  # a shape's centre at most this far from the home tip: the data's offsets
REACH_LIMIT_MM = 110.0  # no point farther from the home tip in the plane: the data's extent (offsets 50 mm + half
#   the largest piece, 60 mm); the letters reach 75 mm


def _arc(cx, cy, r, a0, a1, n=40):
    a = np.linspace(a0, a1, n)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], -1)


def _polygon(n: int, star: bool = False) -> np.ndarray:
    k = np.arange(2 * n + 1 if star else n + 1)
    radius = np.where(k % 2 == 1, 0.45, 1.0) if star else np.ones(len(k))
    a = math.pi / 2 + k * (math.pi / n if star else 2 * math.pi / n)
    return np.stack([radius * np.cos(a), radius * np.sin(a)], -1)


def _spiral(turns: float, inward: bool) -> np.ndarray:
    t = np.linspace(0.0, 1.0, int(120 * turns))
    r = 0.15 + 0.85 * (1 - t if inward else t)
    a = 2 * math.pi * turns * t
    return np.stack([r * np.cos(a), r * np.sin(a)], -1)


def _stroke(seed: int) -> np.ndarray:
    """A smooth random stroke: a sum of three sines per axis with random frequencies and phases."""
    rng = np.random.default_rng([FAMILY_SEED, 1, seed])
    t = np.linspace(0.0, 1.0, 200)
    out = []
    for _ in range(2):
        f, phase, amp = rng.uniform(0.3, 1.6, 3), rng.uniform(0, 2 * math.pi, 3), rng.uniform(0.3, 1.0, 3)
        out.append((amp[:, None] * np.sin(2 * math.pi * f[:, None] * t + phase[:, None])).sum(0))
    return np.stack(out, -1)


GLYPHS = {  # letters and digits as stroke polylines, mm, base at w = 0 (as trajectories.letter_strokes)
    "L": np.array([[0, 120], [0, 0], [70, 0]], float),
    "N": np.array([[0, 0], [0, 120], [70, 0], [70, 120]], float),
    "Z": np.array([[0, 120], [70, 120], [0, 0], [70, 0]], float),
    "M": np.array([[0, 0], [0, 120], [40, 50], [80, 120], [80, 0]], float),
    "V": np.array([[0, 120], [40, 0], [80, 120]], float),
    "7": np.array([[0, 120], [70, 120], [20, 0]], float),
    "2": np.concatenate([_arc(35, 85, 35, math.pi, -0.25 * math.pi), [[0, 0], [75, 0]]]),
    "5": np.concatenate([[[70, 120], [5, 120], [0, 70]], _arc(35, 40, 40, 0.75 * math.pi, -0.8 * math.pi)]),
}


def shapes() -> dict:
    """{name: 2-D polyline (N, 2) mm, scaled into BOX_MM and centred on 0}: the family's shapes before placement."""
    raw = dict(GLYPHS)
    raw.update({"pentagon": _polygon(5), "hexagon": _polygon(6), "star": _polygon(5, star=True),
                "diamond": _polygon(4), "spiral_out_2": _spiral(2.0, False), "spiral_in_1.5": _spiral(1.5, True),
                "spiral_out_1": _spiral(1.0, False)})
    raw.update({f"stroke_{k}": _stroke(k) for k in range(6)})
    out = {}
    for name, points in raw.items():
        points = np.asarray(points, dtype=np.float64)
        span = np.ptp(points, 0)
        scale = min(BOX_MM[0] / max(span[0], 1e-9), BOX_MM[1] / max(span[1], 1e-9))
        points = points * scale
        out[name] = points - (points.min(0) + points.max(0)) / 2
    return out


@dataclass(frozen=True)
class TestPath:
    name: str
    plane_mm: np.ndarray  # (N, 2) polyline in the drawing plane (u, w), mm, relative to the home tip
    depth_mm: float  # moved this far inwards along the plane's normal, where the workspace curves away (mm)
    start_distance_mm: float  # of its first point from the home tip, in the plane, mm


def start_point_mm(path: TestPath, params: RobotParams = RobotParams()) -> np.ndarray:
    """A placed path's first point in space, (3,) mm."""
    return to_3d(path.plane_mm[:1], params, path.depth_mm)[0]


def letters_start_distances_mm() -> list:
    """Each test letter's first point's distance from the home tip, in the plane, mm (the letters' placement)."""
    return [float(np.linalg.norm(letter_strokes(n)[0] - [0.0, 60.0])) for n in LETTERS]


def clear(points_3d: np.ndarray, excluded: list, data_paths: list) -> bool:
    """Clear of the letters and the tuning path (excluded), and no copy of a data path (data_paths)."""
    if any(longest_run_near(points_3d, other, EXCLUSION_MM) >= EXCLUSION_RUN_MM for other in excluded):
        return False
    length = float(np.linalg.norm(np.diff(points_3d, axis=0), axis=1).sum())
    return all(longest_run_near(points_3d, other, EXCLUSION_MM) <= DATA_FRACTION * length for other in data_paths)


def session_paths(dataset) -> list:
    """The data's paths: each session's commanded reference positions (M_k, 3) mm."""
    return [dataset.reference[dataset.session == s, :3] for s in dataset.session_ids]


def reachable(plane2d: np.ndarray, depth_mm: float, params: RobotParams = RobotParams()) -> bool:
    """Whether a placed path passes the letters' check (`reference_files.check_reference`) at the fastest speed."""
    poses = plane_reference(plane2d, depth_mm, "candidate", SPEEDS_MM_S[-1], params).poses  # the fewest points to check
    try:
        check_reference(poses, params)
    except ValueError:
        return False
    return True


def family(data_paths_mm: list, params: RobotParams = RobotParams()) -> list:
    """The placed family [TestPath], in a fixed order. data_paths_mm: the data's paths, one (M_k, 3) array of
    commanded reference positions per session (`session_paths`), none of which a test path may run along."""
    rng = np.random.default_rng(FAMILY_SEED)
    library = shapes()
    names = list(library)
    largest = max(letters_start_distances_mm())
    targets = np.linspace(0.0, REACH_FACTOR * largest, len(names))[rng.permutation(len(names))]
    excluded = [letter_points(n, IK_SPACING_MM, params) for n in EXCLUDED_PATHS]  # each path on its own
    data_paths = [np.asarray(p, dtype=np.float64) for p in data_paths_mm]
    out = []
    for name, target in zip(names, targets):
        shape = library[name]  # centred on 0
        natural = float(np.linalg.norm(shape[0]))  # the start's distance when the shape is centred on home
        distance, placed = float(target), None
        for _ in range(MAX_ROUNDS):
            for _ in range(MAX_TRIES):
                angle = rng.uniform(0, 2 * math.pi)
                candidate = shape - shape[0] + distance * np.array([math.cos(angle), math.sin(angle)])
                if np.linalg.norm(candidate[0] - shape[0]) > CENTRE_LIMIT_MM or \
                        np.linalg.norm(candidate, axis=1).max() > REACH_LIMIT_MM:
                    continue  # outside what the letters and the data span: skip the costly checks
                depth = dome_depth_mm(to_3d(candidate, params), params)  # inside the workspace, as the data's
                if clear(to_3d(resample(candidate, IK_SPACING_MM), params, depth), excluded, data_paths) and \
                        reachable(candidate, depth, params):
                    placed = candidate
                    break
            if placed is not None:
                break
            distance += 0.25 * (natural - distance)  # no placement here: towards the shape centred on home
        if placed is None:
            raise RuntimeError(f"test family: no placement of {name} keeps clear of the data and is reachable")
        out.append(TestPath(name, placed, depth, float(np.linalg.norm(placed[0]))))
    return out


@functools.lru_cache(maxsize=64)
def _grid_ik(key: bytes, shape: tuple, depth_mm: float, params: RobotParams) -> np.ndarray:
    plane2d = np.frombuffer(key).reshape(shape)
    xi, _ = solve_path_ik(to_3d(resample(plane2d, IK_SPACING_MM), params, depth_mm), params)
    return xi


def plane_reference(plane2d: np.ndarray, depth_mm: float, name: str, speed_mm_s: float,
                    params: RobotParams = RobotParams()) -> Reference:
    """A path in the plane as a reference at a tip speed: resampled at constant speed, its orientations from the
    nominal IK on the 1 mm grid, interpolated (as `trajectories.letter`)."""
    points2d = resample(plane2d, speed_mm_s * params.dt_s)
    contiguous = np.ascontiguousarray(plane2d, dtype=np.float64)
    xi_grid = _grid_ik(contiguous.tobytes(), contiguous.shape, float(depth_mm), params)
    return on_ik_grid(name, speed_mm_s, to_3d(points2d, params, depth_mm), xi_grid, IK_SPACING_MM, params)


def references(paths: list, speeds_mm_s=SPEEDS_MM_S, params: RobotParams = RobotParams()) -> list:
    """Every path of the family at every speed, as References (speeds outer, as `trajectories.test_references`)."""
    return [plane_reference(p.plane_mm, p.depth_mm, p.name, v, params) for v in speeds_mm_s for p in paths]
