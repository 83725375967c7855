"""A robot whose sections twist: section k turns about its own axis by c x the bend of the sections beyond it (the
load of the distal tendons routed through it, rad per rad). PCC and the nominal model have no torsion, so on such
a robot the nominal Jacobian's bending directions and tip orientation go wrong with the configuration.

Not part of the shipped robot: the research scripts apply it with `torsion(c)`, which replaces the true robot's
tip kinematics for the duration of a `with` block (data collection, evaluation and the reachability check all go
through `SyntheticTDCR`'s true tip). The letters are planned on the nominal model, which a twisted robot cannot
reach in position and orientation together; `reachable_letter` solves a letter's IK on the twisted robot's own
kinematics instead (the same positions, an orientation it can reach).
"""
from __future__ import annotations

from contextlib import contextmanager

import torch

from tdcr_lite import path_ik, trajectories
from tdcr_lite.kinematics import N_SECTIONS, forward_kinematics, pose_vector
from tdcr_lite.robot import RobotParams, SyntheticTDCR

TORSION = "torsion_per_rad"  # the key of a variant's overrides that sets c (rad/rad)


def twisted_kinematics(lengths_mm: torch.Tensor, torsion_per_rad: float):
    """xi (..., 6) rad -> (position (..., 3) mm, rotation (..., 3, 3)) with each section twisted."""
    def kinematics(xi):
        theta = torch.linalg.vector_norm(xi.reshape(*xi.shape[:-1], N_SECTIONS, 2), dim=-1)  # bend angles, rad
        distal = theta.flip(-1).cumsum(-1).flip(-1) - theta  # bend of the sections beyond each one, rad
        return forward_kinematics(xi, lengths_mm, torsion_per_rad * distal)
    return kinematics


@contextmanager
def torsion(torsion_per_rad: float):
    """Inside the block every SyntheticTDCR's true tip is twisted by torsion_per_rad (0: unchanged)."""
    original = SyntheticTDCR._true_tip
    if torsion_per_rad:
        SyntheticTDCR._true_tip = lambda self: twisted_kinematics(self.lengths, torsion_per_rad)(self.xi)
    try:
        yield
    finally:
        SyntheticTDCR._true_tip = original


def split(overrides: dict) -> tuple[dict, float]:
    """A variant's overrides -> (RobotParams overrides, torsion per rad)."""
    rest = {k: v for k, v in overrides.items() if k != TORSION}
    return rest, float(overrides.get(TORSION, 0.0))


def true_kinematics(params: RobotParams, torsion_per_rad: float):
    """The twisted true robot's kinematics, for `path_ik.true_reach_error(..., kinematics=...)`."""
    return twisted_kinematics(params.true_geometry().lengths(), torsion_per_rad)


def reachable_letter(name: str, speed_mm_s: float, params: RobotParams, torsion_per_rad: float):
    """The letter's positions with orientations from the IK on the twisted true robot (warm-started from the
    nominal reference's first configuration): a reference that robot can reach."""
    nominal = trajectories.letter(name, speed_mm_s, params)
    kinematics = true_kinematics(params, torsion_per_rad)
    xi, _ = path_ik.solve_path_ik(nominal.poses[:, :3], params, xi_start=nominal.config[0], kinematics=kinematics)
    _, rot = kinematics(torch.as_tensor(xi))
    poses = pose_vector(torch.as_tensor(nominal.poses[:, :3]), rot).numpy()
    return trajectories.Reference(name, speed_mm_s, poses, xi)
