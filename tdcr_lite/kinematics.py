"""Piecewise-constant-curvature kinematics of a three-section, nine-tendon continuum robot.

Configuration. Section k (k = 1..3) bends by the vector xi_k = theta_k * (-sin phi_k, cos phi_k) (rad): theta_k is
the bend angle and phi_k the bending-plane angle. xi has no singularity at straight and no angle wrap, unlike
(kappa, phi). The robot's configuration is xi = (xi_1, xi_2, xi_3), 6 numbers, ordered (x1, y1, x2, y2, x3, y3).

Tendons. Tendon j of section k sits at pitch radius r_j and angle psi_j and runs through sections 1..k. Its
shortening (mm) is linear in xi:

    s_j = sum_{i <= k(j)} r_j * (-sin psi_j * xi_{i,x} + cos psi_j * xi_{i,y}),   i.e.  s = A xi,

with A a 9 x 6 block-lower-triangular matrix. For three tendons 120 deg apart the rows of a group sum to zero,
so a common pull of a group (pretension) does not change the shape. Nominal inverse: xi = pinv(A) s.

Forward kinematics. Section k is the exponential of the twist (omega = (xi_x, xi_y, 0), v = (0, 0, L_k)):

    R_k = cos(theta) I + sinc(theta) hat(omega) + f1(theta) omega omega^T
    p_k = L_k * (f1(theta) * (xi_y, -xi_x, 0) + sinc(theta) * e_z),      f1 = (1 - cos theta) / theta^2,

and the tip is T = T_1 T_2 T_3. Lengths in mm, angles in rad. All functions are batched over leading dimensions
and differentiable, with finite values and gradients at exactly zero curvature (see `so3.rodrigues_coefficients`).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch

from . import so3

N_SECTIONS = 3
TENDONS_PER_SECTION = 3
N_TENDONS = N_SECTIONS * TENDONS_PER_SECTION
CONFIG_DIM = 2 * N_SECTIONS


@dataclass(frozen=True)
class Geometry:
    """Geometry of one robot: what the tendon matrix and the forward kinematics need.

    section_lengths_mm: (3,) backbone length of each section, mm.
    tendon_radius_mm:   (9,) pitch radius of each tendon, mm; tendons ordered section by section.
    tendon_angle_rad:   (9,) angular position psi_j of each tendon around the backbone, rad.
    """

    section_lengths_mm: tuple[float, ...]
    tendon_radius_mm: tuple[float, ...]
    tendon_angle_rad: tuple[float, ...]

    def __post_init__(self):
        if len(self.section_lengths_mm) != N_SECTIONS:
            raise ValueError(f"Geometry.section_lengths_mm: expected {N_SECTIONS} values, got {len(self.section_lengths_mm)}")
        for name in ("tendon_radius_mm", "tendon_angle_rad"):
            if len(getattr(self, name)) != N_TENDONS:
                raise ValueError(f"Geometry.{name}: expected {N_TENDONS} values, got {len(getattr(self, name))}")
        if min(self.section_lengths_mm) <= 0 or min(self.tendon_radius_mm) <= 0:
            raise ValueError("Geometry: section lengths and tendon radii must be positive (mm)")

    @staticmethod
    def regular(section_lengths_mm, pitch_radius_mm: float, first_tendon_angle_deg) -> "Geometry":
        """Three tendons per section, 120 deg apart, the first of section k at first_tendon_angle_deg[k]."""
        angles = [np.deg2rad(a0 + 120.0 * m) for a0 in first_tendon_angle_deg for m in range(TENDONS_PER_SECTION)]
        return Geometry(
            tuple(float(x) for x in section_lengths_mm),
            (float(pitch_radius_mm),) * N_TENDONS,
            tuple(float(a) for a in angles),
        )

    def perturbed(self, rng: np.random.Generator, radius_frac: float, angle_rad: float, length_frac: float) -> "Geometry":
        """A copy with uniform relative radius and length errors and additive angle errors (the 'true' robot)."""
        return Geometry(
            tuple(float(x) for x in np.asarray(self.section_lengths_mm) * (1 + rng.uniform(-length_frac, length_frac, N_SECTIONS))),
            tuple(float(x) for x in np.asarray(self.tendon_radius_mm) * (1 + rng.uniform(-radius_frac, radius_frac, N_TENDONS))),
            tuple(float(x) for x in np.asarray(self.tendon_angle_rad) + rng.uniform(-angle_rad, angle_rad, N_TENDONS)),
        )

    def lengths(self, dtype=torch.float64, device=None) -> torch.Tensor:
        return torch.tensor(self.section_lengths_mm, dtype=dtype, device=device)

    def tendon_matrix(self, dtype=torch.float64, device=None) -> torch.Tensor:
        """A (9, 6), mm/rad: tendon shortening s = A @ xi."""
        a = np.zeros((N_TENDONS, CONFIG_DIM))
        for j in range(N_TENDONS):
            k = j // TENDONS_PER_SECTION  # the tendon ends in section k and runs through sections 0..k
            r, psi = self.tendon_radius_mm[j], self.tendon_angle_rad[j]
            for i in range(k + 1):
                a[j, 2 * i] = -r * np.sin(psi)
                a[j, 2 * i + 1] = r * np.cos(psi)
        return torch.tensor(a, dtype=dtype, device=device)


def tendon_section_routing() -> np.ndarray:
    """(9, 3) 0/1 matrix: entry (j, i) is 1 when tendon j runs through section i."""
    route = np.zeros((N_TENDONS, N_SECTIONS))
    for j in range(N_TENDONS):
        route[j, : j // TENDONS_PER_SECTION + 1] = 1.0
    return route


# Rotation entries (row-major 3x3) and position (3) of an arc as a linear map of ten features
# (cos, sinc*wx, sinc*wy, f1*wx^2, f1*wx*wy, f1*wy*wx, f1*wy^2, sinc, f1*wx, f1*wy): one matmul builds all twelve.
#   R = cos I + sinc hat(omega) + f1 omega omega^T,  p / L = (f1*wy, -f1*wx, sinc),  omega = (wx, wy, 0)
_ARC_MAP = np.zeros((10, 12))
for _row, _col, _val in [
    (0, 0, 1), (0, 4, 1), (0, 8, 1),  # cos on the diagonal
    (1, 5, -1), (1, 7, 1),  # sinc*wx: R[1,2] = -sinc wx, R[2,1] = +sinc wx
    (2, 2, 1), (2, 6, -1),  # sinc*wy: R[0,2] = +sinc wy, R[2,0] = -sinc wy
    (3, 0, 1), (4, 1, 1), (5, 3, 1), (6, 4, 1),  # f1 omega omega^T
    (7, 11, 1), (8, 10, -1), (9, 9, 1),  # position / L
]:
    _ARC_MAP[_row, _col] = _val


@functools.lru_cache(maxsize=16)
def _arc_map(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.as_tensor(_ARC_MAP, dtype=dtype, device=device)


@functools.lru_cache(maxsize=16)
def _homogeneous_row(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=dtype, device=device)


def _arc(w2: torch.Tensor, length_mm: torch.Tensor,
         coefficients: tuple | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """One constant-curvature arc: bending vector w2 (..., 2) rad, length (...) mm -> R (..., 3, 3), p (..., 3).
    coefficients: `so3.rodrigues_coefficients` of |w2|^2, where already computed."""
    cos, sinc, f1 = coefficients or so3.rodrigues_coefficients((w2 * w2).sum(-1))
    outer = (w2[..., :, None] * w2[..., None, :]).flatten(-2)  # wx^2, wx*wy, wy*wx, wy^2
    sinc, f1 = sinc[..., None], f1[..., None]
    features = torch.cat([cos[..., None], sinc * w2, f1 * outer, sinc, f1 * w2], -1)
    out = features @ _arc_map(w2.dtype, w2.device)
    return out[..., :9].unflatten(-1, (3, 3)), length_mm[..., None] * out[..., 9:]


def _arc_derivatives(w2: torch.Tensor, length_mm: torch.Tensor, t: torch.Tensor,
                     coefficients: tuple) -> tuple[torch.Tensor, torch.Tensor]:
    """d R / d w2 (..., 2, 3, 3) and d p / d w2 (..., 2, 3) mm/rad of `_arc`, analytically: the features' chain
    rule through t = |w2|^2 plus their explicit dependence on w2 (coefficients: `so3.rodrigues_coefficients(t)`)."""
    _, sinc, f1 = coefficients
    d_cos, d_sinc, d_f1 = so3.rodrigues_derivatives(t, coefficients)
    outer = (w2[..., :, None] * w2[..., None, :]).flatten(-2)
    d_t = torch.cat([d_cos[..., None], d_sinc[..., None] * w2, d_f1[..., None] * outer, d_sinc[..., None],
                     d_f1[..., None] * w2], -1)  # d features / d t (..., 10)
    eye = torch.eye(2, dtype=w2.dtype, device=w2.device)
    d_outer = (eye[:, :, None] * w2[..., None, None, :] + w2[..., None, :, None] * eye[:, None, :]).flatten(-2)
    zero = torch.zeros(*w2.shape[:-1], 2, 1, dtype=w2.dtype, device=w2.device)
    sinc, f1 = sinc[..., None, None], f1[..., None, None]
    explicit = torch.cat([zero, sinc * eye, f1 * d_outer, zero, f1 * eye], -1)  # (..., 2, 10)
    d_out = (2.0 * w2[..., :, None] * d_t[..., None, :] + explicit) @ _arc_map(w2.dtype, w2.device)  # (..., 2, 12)
    return d_out[..., :9].unflatten(-1, (3, 3)), length_mm[..., None, None] * d_out[..., 9:]


def section_transforms(xi: torch.Tensor, lengths_mm: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-section transforms. xi (..., 6) rad, lengths (3,) mm -> R (..., 3, 3, 3), p (..., 3, 3) mm."""
    return _arc(xi.unflatten(-1, (N_SECTIONS, 2)), lengths_mm)


def forward_kinematics(xi: torch.Tensor, lengths_mm: torch.Tensor,
                       twist_rad: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Tip pose T = T_1 T_2 T_3. xi (..., 6) rad, lengths (3,) mm -> position (..., 3) mm, rotation (..., 3, 3).

    twist_rad (..., 3), optional: section k's end is also turned about its own axis by twist_k (torsion, which
    PCC leaves out), T_k = [R_k Rz(twist_k), p_k]; everything distal turns with it.
    """
    rot, pos = section_transforms(xi, lengths_mm)
    if twist_rad is not None:
        c, s = torch.cos(twist_rad), torch.sin(twist_rad)
        zero, one = torch.zeros_like(c), torch.ones_like(c)
        rz = torch.stack([c, -s, zero, s, c, zero, zero, zero, one], -1).unflatten(-1, (3, 3))  # (..., 3, 3, 3)
        rot = rot @ rz
    # Homogeneous 4x4 transforms, composed with two matmuls.
    bottom = _homogeneous_row(xi.dtype, xi.device).expand(*rot.shape[:-2], 1, 4)
    t = torch.cat([torch.cat([rot, pos[..., None]], -1), bottom], -2)  # (..., 3, 4, 4)
    tip = t[..., 0, :, :] @ t[..., 1, :, :] @ t[..., 2, :, :]
    return tip[..., :3, 3], tip[..., :3, :3]


def section_torsion(xi: torch.Tensor, torsion_per_rad: float) -> torch.Tensor:
    """The twist (..., 3) rad of each section when section k turns about its own axis by torsion_per_rad x the bend
    of the sections beyond it (the load of the distal tendons routed through it): `forward_kinematics`' twist_rad."""
    theta = torch.linalg.vector_norm(xi.reshape(*xi.shape[:-1], N_SECTIONS, 2), dim=-1)  # bend angles, rad
    return torsion_per_rad * (theta.flip(-1).cumsum(-1).flip(-1) - theta)


def _homogeneous(rot: torch.Tensor, pos: torch.Tensor, last: float) -> torch.Tensor:
    """[[rot, pos], [0 0 0 last]] (..., 4, 4): a transform (last 1) or its derivative (last 0)."""
    bottom = _homogeneous_row(rot.dtype, rot.device) * last
    return torch.cat([torch.cat([rot, pos[..., None]], -1), bottom.expand(*rot.shape[:-2], 1, 4)], -2)


def pose_jacobian(xi: torch.Tensor, lengths_mm: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """The tip pose and its derivatives, analytically (no autograd): xi (..., 6) rad, lengths (3,) mm ->
    position (..., 3) mm, rotation (..., 3, 3), d position / d xi (..., 3, 6) mm/rad, d rotation / d xi
    (..., 3, 3, 6) 1/rad. The pose is `forward_kinematics`' to the bit; the derivatives are d T / d xi_k =
    T_1..T_{k-1} (d T_k / d xi_k) T_{k+1}..T_3."""
    w2 = xi.unflatten(-1, (N_SECTIONS, 2))
    t2 = (w2 * w2).sum(-1)
    coefficients = so3.rodrigues_coefficients(t2)  # once, for the pose and its derivatives
    rot, pos = _arc(w2, lengths_mm, coefficients)
    d_rot, d_pos = _arc_derivatives(w2, lengths_mm, t2, coefficients)  # (..., 3, 2, 3, 3), (..., 3, 2, 3)
    t = _homogeneous(rot, pos, 1.0)  # (..., 3, 4, 4)
    d_t = _homogeneous(d_rot, d_pos, 0.0)  # (..., 3, 2, 4, 4)
    first_two = t[..., 0, :, :] @ t[..., 1, :, :]
    tip = first_two @ t[..., 2, :, :]
    d_tip = torch.cat([d_t[..., 0, :, :, :] @ (t[..., 1, :, :] @ t[..., 2, :, :])[..., None, :, :],
                       t[..., None, 0, :, :] @ d_t[..., 1, :, :, :] @ t[..., None, 2, :, :],
                       first_two[..., None, :, :] @ d_t[..., 2, :, :, :]], -3)  # (..., 6, 4, 4)
    return (tip[..., :3, 3], tip[..., :3, :3], d_tip[..., :3, 3].transpose(-1, -2),
            d_tip[..., :3, :3].movedim(-3, -1))


def backbone_points(xi: torch.Tensor, lengths_mm: torch.Tensor, points_per_section: int = 20) -> torch.Tensor:
    """Points along the backbone for drawing. xi (..., 6) -> (..., 1 + 3*points_per_section, 3) mm, base first.

    The first fraction s of a constant-curvature section is an arc with bending s*xi_k and length s*L_k.
    """
    s = torch.linspace(0, 1, points_per_section + 1, dtype=xi.dtype, device=xi.device)[1:]
    r_base = torch.eye(3, dtype=xi.dtype, device=xi.device).expand(*xi.shape[:-1], 3, 3)
    p_base = torch.zeros(*xi.shape[:-1], 3, dtype=xi.dtype, device=xi.device)
    points = [p_base[..., None, :]]
    for k in range(N_SECTIONS):
        xi_k = xi[..., 2 * k : 2 * k + 2]
        rot, local = _arc(s[:, None] * xi_k[..., None, :], s * lengths_mm[k])  # (..., n, 3, 3), (..., n, 3)
        points.append(p_base[..., None, :] + (r_base[..., None, :, :] @ local[..., None]).squeeze(-1))
        p_base = points[-1][..., -1, :]
        r_base = r_base @ rot[..., -1, :, :]
    return torch.cat(points, -2)


def xi_from_angles(theta_rad, phi_rad) -> torch.Tensor:
    """Configuration xi (..., 6) from bend angles theta (..., 3) and bending-plane angles phi (..., 3), rad."""
    theta = torch.as_tensor(theta_rad, dtype=torch.float64)
    phi = torch.as_tensor(phi_rad, dtype=torch.float64)
    return torch.stack((-theta * torch.sin(phi), theta * torch.cos(phi)), -1).flatten(-2)


# The home configuration, paper-like: away from the straight, planar and equal-angle singular sets.
HOME_THETA_RAD = (0.45, 0.30, 0.35)
HOME_PHI_RAD = (0.0, -math.pi / 3, math.pi / 3)


def home_config() -> np.ndarray:
    """xi (6,) rad of the home pose (tip near (269, -47, 517) mm on the nominal robot)."""
    return xi_from_angles(HOME_THETA_RAD, HOME_PHI_RAD).numpy()


def pose_vector(p_mm: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Pose as 6 numbers: (position (3, mm), rotation vector (3, rad)). (..., 3), (..., 3, 3) -> (..., 6)."""
    return torch.cat([p_mm, so3.log(rot)], -1)


class NominalModel:
    """The ideal robot the controllers are designed with: xi = pinv(A) l, then the PCC forward kinematics.

    No hysteresis, friction, slack, lag, drift or noise, and the nominal (not the true) geometry. Motor lengths
    l (..., 9) in mm, positive = tendon pulled in.
    """

    def __init__(self, geometry: Geometry, dtype=torch.float64, device=None):
        self.geometry = geometry
        self.tendon_matrix = geometry.tendon_matrix(dtype, device)  # (9, 6)
        self.tendon_pinv = torch.linalg.pinv(self.tendon_matrix)  # (6, 9)
        self.lengths_mm = geometry.lengths(dtype, device)

    def config(self, motor_mm: torch.Tensor) -> torch.Tensor:
        """xi (..., 6) rad from motor lengths (..., 9) mm."""
        return motor_mm @ self.tendon_pinv.T

    def motors(self, xi: torch.Tensor) -> torch.Tensor:
        """Motor lengths (..., 9) mm that produce configuration xi (..., 6) on the ideal robot."""
        return xi @ self.tendon_matrix.T

    def tip(self, motor_mm: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Tip position (..., 3) mm and rotation (..., 3, 3) from motor lengths (..., 9) mm."""
        return forward_kinematics(self.config(motor_mm), self.lengths_mm)

    def tip_pose(self, motor_mm: torch.Tensor) -> torch.Tensor:
        """Tip pose (..., 6): position mm, rotation vector rad."""
        return pose_vector(*self.tip(motor_mm))
