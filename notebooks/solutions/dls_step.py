"""Reference solution of notebook 04's exercise: the weighted damped least squares of eq. (4)."""
import torch

from tdcr_lite.actions import constrain_action


def dls_step(jac, v, w_rotation_mm_per_rad, damping):
    w = torch.tensor([1.0] * 3 + [w_rotation_mm_per_rad**2] * 3, dtype=jac.dtype)  # W: rotation errors scaled by w_R
    jtw = jac.transpose(-1, -2) * w  # J^T W, (B, 9, 6)
    jtwj = jtw @ jac
    mu2 = damping**2 * jtwj.diagonal(dim1=-2, dim2=-1).sum(-1) / 9  # damping relative to the Jacobian's scale
    a = torch.linalg.solve(jtwj + mu2[:, None, None] * torch.eye(9, dtype=jac.dtype), jtw @ v[..., None])[..., 0]
    return constrain_action(a)  # the action constraint
