"""The inverse kinematics behind every reference, and the floor the true robot sets.

A reference's orientation is reachable by construction: a smooth regularised inverse kinematics of the nominal
model along the path,

    xi_k = argmin |p(xi) - p*_k|^2 + w_smooth |xi - xi_{k-1}|^2 + w_home |xi - xi_home|^2   (Gauss-Newton, warm-started)

and R*_k = R(xi_k). References are planned on the nominal model, as a real robot's would be; `true_reach_error`
measures how closely the true robot, with its own geometry, can reach them.
"""
from __future__ import annotations

import numpy as np
import torch
from torch.func import jacrev, vmap

from .kinematics import forward_kinematics, home_config, pose_jacobian
from .robot import RobotParams, true_tip_kinematics


def path_kinematics(params: RobotParams):
    """The kinematics a reference is solved on, the nominal model's: xi (..., 6) rad -> (position (..., 3) mm,
    rotation (..., 3, 3))."""
    lengths = params.nominal_model().lengths_mm
    return lambda xi: forward_kinematics(xi, lengths)


def true_robot_kinematics(params: RobotParams):
    """The true robot's kinematics (its own section lengths and torsion, `robot.true_tip_kinematics`): xi (..., 6)
    rad -> (position mm, rotation)."""
    return true_tip_kinematics(params, params.true_geometry().lengths())


def solve_path_ik(points_mm: np.ndarray, params: RobotParams = RobotParams(), w_smooth: float = 10.0,
                  w_home: float = 0.01, iterations: int = 4, xi_start=None, true_robot: bool = False,
                  step_tol_rad: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Regularised, warm-started Gauss-Newton IK along points (T, 3) mm, or a batch of paths (B, T, 3) solved
    together, on the nominal model (true_robot: on the true robot's own kinematics, `true_robot_kinematics`, what
    that robot can reach), starting from xi_start (6,)
    or (B, 6) rad (default: the home configuration): the smoothing term ties each point's solution to the
    previous one, and the first point's to xi_start. With step_tol_rad, a point's iterations stop early once
    every path's Gauss-Newton step is smaller than that (rad).

    Returns the configurations (T, 6) rad and the position residuals (T,) mm ((B, T, 6) and (B, T) for a batch).
    """
    if not true_robot:  # the nominal model: position and Jacobian analytically (`pose_jacobian`, 4x autograd's speed)
        lengths = params.nominal_model().lengths_mm
        fk = lambda x: forward_kinematics(x, lengths)[0]  # noqa: E731
        fk_and_jac = lambda x: pose_jacobian(x, lengths)[::2]  # noqa: E731
    else:
        kinematics = true_robot_kinematics(params)
        fk = lambda x: kinematics(x)[0]  # noqa: E731
        fk_and_jac = lambda x: (fk(x), vmap(jacrev(fk))(x))  # noqa: E731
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
            p, j = fk_and_jac(xi)  # (B, 3), (B, 3, 6)
            r = p - p_star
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


def true_reach_error(poses, params: RobotParams = RobotParams(), orientation_weight_mm_per_rad: float = 100.0,
                     rounds: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """How closely the *true* robot (its own geometry, `true_robot_kinematics(params)`) can reach each pose (T, 6)
    mm and rad: min over xi of |p(xi) - p*|^2 + w^2 |Log(R*^T R(xi))|^2 per pose, by L-BFGS from straight.
    References are made on the nominal model; this is the floor no controller can beat on the robot. Returns the
    residual position (T,) mm and orientation (T,) deg errors."""
    from . import so3

    target = torch.as_tensor(np.asarray(poses, dtype=np.float64))
    target_r = so3.exp(target[:, 3:])
    kin = true_robot_kinematics(params)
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
