"""How near the logged data come to a path: the distance from each of its points to the nearest logged sample, in
tip position and in motor lengths (the main job's `dataset_coverage`, and `research/tuning_shapes.py`)."""
from __future__ import annotations

import numpy as np
import torch

from .. import data, trajectories
from ..robot import RobotParams


def _nearest(points, cloud) -> np.ndarray:
    """Distance from each point to the nearest point of a cloud (same units)."""
    return torch.cdist(torch.as_tensor(points), torch.as_tensor(cloud)).min(1).values.numpy()


def tip_distance_mm(tips_mm, dataset: data.Dataset) -> np.ndarray:
    """Distance (P,) mm from each tip position (P, 3) mm to the nearest noise-free tip position of the data."""
    return _nearest(np.atleast_2d(np.asarray(tips_mm, dtype=np.float64)), dataset.true_pose[:, :3].astype(np.float64))


def coverage(tips_mm, configs_rad, dataset: data.Dataset, params: RobotParams = RobotParams()) -> dict:
    """How near the data come to a path: for each of its tip positions (N, 3) mm and configurations (N, 6) rad,
    the distance to the nearest logged sample in tip position (against the noise-free tip) and in motor lengths
    (the nominal model's motors against the measured ones); median and max over the points, mm."""
    d_motor = _nearest(params.nominal_model().motors(torch.as_tensor(configs_rad)).numpy(),
                       dataset.obs[:, :9].astype(np.float64))
    d_tip = tip_distance_mm(tips_mm, dataset)
    return {"motor_median_mm": float(np.median(d_motor)), "motor_max_mm": float(d_motor.max()),
            "tip_median_mm": float(np.median(d_tip)), "tip_max_mm": float(d_tip.max())}


def letter_coverage(dataset: data.Dataset, params: RobotParams = RobotParams()) -> dict:
    """How near the data come to the test letters: for every point of R, O, B, T and the line (every 1 mm of
    arc), the distance to the nearest logged sample in motor lengths (mm, the nominal IK's motors against the
    measured ones) and in tip position (mm, the letter against the noise-free tip); median and max over the
    points, beside the same measure between neighbouring samples of the data (their own spacing)."""
    out = {}
    for name in trajectories.LETTERS:
        points, xi = trajectories.letter_grid(name, params)
        out[name] = coverage(points[::5], xi[::5], dataset, params)
    motors = dataset.obs[:, :9].astype(np.float64)
    same = dataset.session[1:] == dataset.session[:-1]
    step = np.linalg.norm(np.diff(motors, axis=0), axis=1)[same]
    out["data_neighbour_spacing_motor_median_mm"] = float(np.median(step))
    return out
