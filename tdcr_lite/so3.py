"""Rotations: hat map, exponential and logarithm of SO(3), geodesic angle.

Everything is batched over leading dimensions and differentiable, including at exactly zero rotation: the
trigonometric coefficients are written in t = theta^2 and replaced by their Taylor series near zero with the
"double where" trick, so the branch that is not used never sees a division by zero (values AND gradients stay
finite). Angles are in rad.
"""
from __future__ import annotations

import math

import torch

# Below this value of t = theta^2 (rad^2) the Taylor series is used. The first dropped term is t^4/9! < 3e-14,
# so the series is exact to float64 rounding there, and the closed form is well conditioned above it.
SERIES_THRESHOLD = 1e-2


def hat(w: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrix of w: hat(w) @ x = cross(w, x). Shape (..., 3) -> (..., 3, 3)."""
    wx, wy, wz = w.unbind(-1)
    zero = torch.zeros_like(wx)
    return torch.stack((zero, -wz, wy, wz, zero, -wx, -wy, wx, zero), dim=-1).unflatten(-1, (3, 3))


def vee(m: torch.Tensor) -> torch.Tensor:
    """Inverse of `hat` applied to the skew part: (..., 3, 3) -> (..., 3), vee(M) = axial vector of (M - M^T)/2."""
    return 0.5 * torch.stack(
        (m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]), dim=-1
    )


def _autograd_off() -> bool:
    """Without autograd the closed forms are accurate for every theta > 0 (no cancellation anywhere), so the
    Taylor branch, which exists only to keep gradients exact near zero, can be skipped. The robot steps under
    no_grad, where this roughly halves the cost of these functions at batch 1."""
    return not torch.is_grad_enabled()


def rodrigues_coefficients(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(cos theta, sin(theta)/theta, (1 - cos theta)/theta^2) as functions of t = theta^2 >= 0 (rad^2).

    Safe at t = 0 for values and gradients. (1 - cos)/theta^2 is computed as 0.5*(sin(theta/2)/(theta/2))^2,
    which has no cancellation for small theta.
    """
    if _autograd_off():
        return _closed_form(t.clamp_min(torch.finfo(t.dtype).tiny))  # clamp: no 0/0 at exactly zero
    small = t < SERIES_THRESHOLD
    t_safe = torch.where(small, torch.ones_like(t), t)  # the closed-form branch never sees t = 0
    closed, series = _closed_form(t_safe), _series(t)
    return tuple(torch.where(small, a, b) for a, b in zip(series, closed))


def rodrigues_derivatives(t: torch.Tensor, coefficients: tuple) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The derivatives of `rodrigues_coefficients` with respect to t = theta^2 (1/rad^2): d cos, d sinc, d f1,
    from the coefficients `rodrigues_coefficients(t)` gave (at or above SERIES_THRESHOLD they are the closed
    forms). The Taylor series below SERIES_THRESHOLD, with or without autograd: the closed forms of the
    derivatives cancel for small theta (cos - sinc ~ -t/3)."""
    cos, sinc, f1 = coefficients
    small = t < SERIES_THRESHOLD
    t_safe = torch.where(small, torch.ones_like(t), t)
    closed = (-0.5 * sinc, (cos - sinc) / (2.0 * t_safe), (0.5 * sinc - f1) / t_safe)
    return tuple(torch.where(small, a, b) for a, b in zip(_series_derivatives(t), closed))


def _series_derivatives(t):
    t2 = t * t
    f1 = _series(t)[2]
    d_f1 = -1.0 / 24.0 + t / 360.0 - t2 / 13440.0
    return -(d_f1 * t + f1), -1.0 / 6.0 + t / 60.0 - t2 / 1680.0, d_f1


def _closed_form(t):
    theta = torch.sqrt(t)
    half = 0.5 * theta
    sinc = torch.sin(theta) / theta
    f1 = 0.5 * (torch.sin(half) / half) ** 2
    return torch.cos(theta), sinc, f1


def _series(t):
    t2 = t * t
    sinc = 1.0 - t / 6.0 + t2 / 120.0 - t2 * t / 5040.0
    f1 = 0.5 - t / 24.0 + t2 / 720.0 - t2 * t / 40320.0
    return 1.0 - f1 * t, sinc, f1


def exp(w: torch.Tensor) -> torch.Tensor:
    """Rotation matrix of the rotation vector w (rad). Shape (..., 3) -> (..., 3, 3).

    Rodrigues in the form R = cos(theta) I + sinc(theta) hat(w) + f1(theta) w w^T.
    """
    t = (w * w).sum(-1)
    cos, sinc, f1 = rodrigues_coefficients(t)
    eye = torch.eye(3, dtype=w.dtype, device=w.device)
    return (
        cos[..., None, None] * eye
        + sinc[..., None, None] * hat(w)
        + f1[..., None, None] * (w[..., :, None] * w[..., None, :])
    )


def log(r: torch.Tensor) -> torch.Tensor:
    """Rotation vector (rad) of a rotation matrix, angle in [0, pi]. Shape (..., 3, 3) -> (..., 3).

    The angle comes from atan2(|vee|, (tr - 1)/2), which is accurate everywhere. Away from pi the axis is
    vee(R)/sin(theta); within 0.1 rad of pi that division is ill-conditioned, so the axis is read off the
    symmetric part (R + R^T)/2 - cos(theta) I = (1 - cos theta) n n^T instead, with its sign taken from vee(R).
    """
    v = vee(r)
    s = torch.linalg.vector_norm(v, dim=-1)
    c = 0.5 * (r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0)
    theta = torch.atan2(s, c)
    near_pi = theta > math.pi - 0.1
    if _autograd_off() and not bool(near_pi.any()):
        # theta / s is accurate down to s = 0 (atan2(s, c) / s -> 1); the clamp only avoids 0/0.
        return v * (theta / s.clamp_min(torch.finfo(s.dtype).tiny))[..., None]
    # Regular branch: w = v * theta / sin(theta); theta/sin(theta) = 1 + t/6 + 7 t^2/360 near 0.
    t = theta * theta
    small = t < SERIES_THRESHOLD
    s_safe = torch.where(small, torch.ones_like(s), s)
    ratio = torch.where(small, 1.0 + t / 6.0 + 7.0 * t * t / 360.0, theta / s_safe)
    w_regular = v * ratio[..., None]
    # Near-pi branch.
    sym = 0.5 * (r + r.transpose(-1, -2)) - c[..., None, None] * torch.eye(3, dtype=r.dtype, device=r.device)
    col = sym.diagonal(dim1=-2, dim2=-1).argmax(-1)
    n = torch.gather(sym, -1, col[..., None, None].expand(*sym.shape[:-1], 1)).squeeze(-1)
    n_norm = torch.linalg.vector_norm(n, dim=-1, keepdim=True)
    n = n / torch.where(near_pi[..., None], n_norm, torch.ones_like(n_norm))
    sign = torch.where((n * v).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(r.dtype)
    w_pi = n * sign * theta[..., None]
    return torch.where(near_pi[..., None], w_pi, w_regular)


def geodesic_angle(r1: torch.Tensor, r2: torch.Tensor) -> torch.Tensor:
    """Angle (rad) of the relative rotation R1^T R2, the authors' orientation error. (..., 3, 3) x2 -> (...)."""
    rel = r1.transpose(-1, -2) @ r2
    s = torch.linalg.vector_norm(vee(rel), dim=-1)
    c = 0.5 * (rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0)
    return torch.atan2(s, c)
