"""References a variant robot can reach: the letters' positions with orientations from the IK on that robot's own
kinematics (`path_ik.solve_path_ik(..., true_robot=True)`).

The letters are planned on the nominal model. A robot whose sections twist (`RobotParams.section_torsion_per_rad`,
0 for the shipped robot) cannot reach them in position and orientation together, so on it a tracking error would
be the reference's as much as the controller's; `reachable_letter` gives the same positions with an orientation it
can reach.
"""
from __future__ import annotations

import torch

from tdcr_lite import path_ik, trajectories
from tdcr_lite.kinematics import pose_vector
from tdcr_lite.robot import RobotParams


def reachable_letter(name: str, speed_mm_s: float, params: RobotParams) -> trajectories.Reference:
    """The letter's positions with orientations from the IK on params' true robot (warm-started from the nominal
    reference's first configuration)."""
    nominal = trajectories.letter(name, speed_mm_s, params)
    xi, _ = path_ik.solve_path_ik(nominal.poses[:, :3], params, xi_start=nominal.config[0], true_robot=True)
    _, rot = path_ik.true_robot_kinematics(params)(torch.as_tensor(xi))
    poses = pose_vector(torch.as_tensor(nominal.poses[:, :3]), rot).numpy()
    return trajectories.Reference(name, speed_mm_s, poses, xi)
