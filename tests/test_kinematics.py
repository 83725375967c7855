import math

import numpy as np
import pytest
import torch

from tdcr_lite import kinematics as K
from tdcr_lite import so3

GEOM = K.Geometry.regular((200.0, 210.0, 190.0), 42.0, (0.0, 80.0, 40.0))
L = GEOM.lengths()


def test_straight_tip_is_on_the_axis_with_identity_orientation():
    p, r = K.forward_kinematics(torch.zeros(6, dtype=torch.float64), L)
    assert torch.allclose(p, torch.tensor([0.0, 0.0, 600.0], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(r, torch.eye(3, dtype=torch.float64), atol=1e-15)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_values_and_gradients_finite_at_exactly_zero_curvature(dtype):
    xi = torch.zeros(6, dtype=dtype, requires_grad=True)
    p, r = K.forward_kinematics(xi, L.to(dtype))
    loss = p.sum() + r.sum() + so3.log(r).sum() + so3.exp(xi[:3]).sum()
    (grad,) = torch.autograd.grad(loss, xi)
    assert torch.isfinite(p).all() and torch.isfinite(r).all()
    assert torch.isfinite(grad).all()
    # The position Jacobian at straight is known: bending section k by d(xi_y) moves the tip along +x by
    # (L_k/2 + sum of the later lengths) per rad; check one entry against that.
    jac = torch.autograd.functional.jacobian(lambda x: K.forward_kinematics(x, L.double())[0], torch.zeros(6, dtype=torch.float64))
    assert jac[0, 1].item() == pytest.approx(200.0 / 2 + 210.0 + 190.0, rel=1e-12)


def _rodrigues_numpy(axis, angle):
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize("theta,phi", [(0.7, 0.0), (1.2, 2.0), (1e-5, -1.0), (0.3, -2.5)])
def test_single_bent_section_matches_independent_closed_form(theta, phi):
    xi = torch.tensor([-theta * math.sin(phi), theta * math.cos(phi), 0, 0, 0, 0], dtype=torch.float64)
    p, r = K.forward_kinematics(xi, L)
    # Planar arc of length L1 and angle theta in the plane at angle phi, then two straight sections.
    l1, rest = 200.0, 210.0 + 190.0
    radial, axial = l1 * (1 - math.cos(theta)) / theta, l1 * math.sin(theta) / theta
    arc_end = np.array([radial * math.cos(phi), radial * math.sin(phi), axial])
    rot = _rodrigues_numpy(np.array([-math.sin(phi), math.cos(phi), 0.0]), theta)
    expected = arc_end + rot @ np.array([0, 0, rest])
    np.testing.assert_allclose(p.numpy(), expected, atol=1e-9)
    np.testing.assert_allclose(r.numpy(), rot, atol=1e-12)


def test_autograd_and_no_grad_paths_agree():
    xi = torch.randn(50, 6, dtype=torch.float64) * torch.logspace(-9, 0, 50, dtype=torch.float64)[:, None]
    with torch.no_grad():
        p0, r0 = K.forward_kinematics(xi, L)
    p1, r1 = K.forward_kinematics(xi.clone().requires_grad_(True), L)
    assert torch.allclose(p0, p1.detach(), atol=1e-10, rtol=0)
    assert torch.allclose(r0, r1.detach(), atol=1e-14, rtol=0)


def test_gradient_matches_finite_differences():
    xi = torch.tensor([0.3, -0.2, 0.1, 0.4, -0.05, 0.02], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: K.forward_kinematics(x, L)[0], (xi,))
    xi0 = torch.tensor([1e-4, 0.0, 0.0, 0.0, 0.0, 0.0], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: K.forward_kinematics(x, L)[1], (xi0,))


@pytest.mark.parametrize("grad", [False, True])
def test_the_analytic_jacobian_is_autograds(grad):
    """pose_jacobian against autograd of forward_kinematics, from straight (exactly zero bends) to large bends,
    with autograd on and off (other branches of the Rodrigues coefficients)."""
    from torch.func import jacrev, vmap

    g = torch.Generator().manual_seed(0)
    xi = torch.randn(60, 6, generator=g, dtype=torch.float64) * torch.logspace(-9, 0.2, 60, dtype=torch.float64)[:, None]
    xi[0], xi[1, 2:] = 0.0, 0.0
    want_p = vmap(jacrev(lambda x: K.forward_kinematics(x, L)[0]))(xi)
    want_r = vmap(jacrev(lambda x: K.forward_kinematics(x, L)[1]))(xi)
    with torch.set_grad_enabled(grad):
        p, r, jp, jr = K.pose_jacobian(xi, L)
        p0, r0 = K.forward_kinematics(xi, L)
    assert torch.equal(p, p0) and torch.equal(r, r0)  # the pose is forward_kinematics' to the bit
    assert jp.shape == (60, 3, 6) and jr.shape == (60, 3, 3, 6)
    assert torch.allclose(jp, want_p, rtol=0, atol=1e-12 * float(want_p.abs().max()))
    assert torch.allclose(jr, want_r, rtol=0, atol=1e-12)
    wrong = K.pose_jacobian(xi, L * 1.01)[2]  # the check can fail: other lengths, another Jacobian
    assert not torch.allclose(wrong, want_p, rtol=0, atol=1e-6)


@pytest.mark.parametrize("grad", [False, True])
def test_log_inverts_exp_everywhere_including_zero_and_near_pi(grad):
    g = torch.Generator().manual_seed(0)
    axis = torch.nn.functional.normalize(torch.randn(400, 3, generator=g, dtype=torch.float64), dim=-1)
    f64 = dict(dtype=torch.float64)
    angle = torch.cat([torch.zeros(1, **f64), torch.logspace(-8, 0, 99, **f64),
                       torch.rand(200, generator=g, **f64) * math.pi, math.pi - torch.logspace(-7, -1, 100, **f64)])
    w = axis * angle[:, None]
    with torch.set_grad_enabled(grad):
        back = so3.log(so3.exp(w))
    assert torch.allclose(back, w, atol=1e-7)
    assert torch.allclose(so3.geodesic_angle(so3.exp(w), torch.eye(3, dtype=torch.float64)), angle, atol=1e-7)


def test_tendon_matrix_structure_and_nominal_inverse():
    a = GEOM.tendon_matrix()
    assert a.shape == (9, 6)
    assert torch.allclose(a.view(3, 3, 6).sum(1), torch.zeros(3, 6, dtype=torch.float64), atol=1e-12)  # pretension invisible
    assert torch.all(a[:3, 2:] == 0) and torch.all(a[3:6, 4:] == 0)  # tendons only act on sections they cross
    model = K.NominalModel(GEOM)
    xi = torch.randn(10, 6, dtype=torch.float64) * 0.3
    assert torch.allclose(model.config(model.motors(xi)), xi, atol=1e-12)
    assert torch.allclose(model.tip_pose(model.motors(xi))[:, :3], K.forward_kinematics(xi, L)[0], atol=1e-9)


def test_backbone_points_end_at_the_tip():
    xi = K.xi_from_angles([0.45, 0.3, 0.35], [0.0, -1.0, 1.0])
    pts = K.backbone_points(xi, L, 10)
    assert pts.shape == (31, 3)
    assert torch.allclose(pts[-1], K.forward_kinematics(xi, L)[0], atol=1e-10)
    seg = (pts[1:] - pts[:-1]).norm(dim=-1).sum()
    assert 0.99 * 600 < seg.item() <= 600.0 + 1e-9  # chords of arcs are slightly shorter than the arcs


def test_geometry_rejects_bad_input():
    with pytest.raises(ValueError, match="section_lengths_mm"):
        K.Geometry((1.0, 2.0), (1.0,) * 9, (0.0,) * 9)
    with pytest.raises(ValueError, match="positive"):
        K.Geometry((1.0, 2.0, -3.0), (1.0,) * 9, (0.0,) * 9)


def test_section_twist_turns_everything_distal_about_the_section_axis():
    xi = torch.tensor([0.2, -0.1, 0.3, 0.25, -0.2, 0.1], dtype=torch.float64)
    p0, r0 = K.forward_kinematics(xi, L)
    p_zero, r_zero = K.forward_kinematics(xi, L, torch.zeros(3, dtype=torch.float64))
    assert torch.allclose(p_zero, p0, atol=1e-12) and torch.allclose(r_zero, r0, atol=1e-14)
    # Straight: the tip stays on the axis, turned about z by the summed twist.
    tau = torch.tensor([0.1, -0.3, 0.5], dtype=torch.float64)
    p, r = K.forward_kinematics(torch.zeros(6, dtype=torch.float64), L, tau)
    assert torch.allclose(p, torch.tensor([0.0, 0.0, 600.0], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(r, so3.exp(torch.tensor([0.0, 0.0, 0.3], dtype=torch.float64)), atol=1e-14)
    # A twist of the last section turns the tip frame only; of the first, it moves the distal sections too.
    p3, r3 = K.forward_kinematics(xi, L, torch.tensor([0.0, 0.0, 0.4], dtype=torch.float64))
    assert torch.allclose(p3, p0, atol=1e-12)
    assert torch.allclose(r3, r0 @ so3.exp(torch.tensor([0.0, 0.0, 0.4], dtype=torch.float64)), atol=1e-14)
    p1, _ = K.forward_kinematics(xi, L, torch.tensor([0.4, 0.0, 0.0], dtype=torch.float64))
    assert (p1 - p0).norm() > 10.0
