"""Statistical tests of the reference augmentation (section III) over many samples."""
import math

import numpy as np
import pytest
import torch

from tdcr_lite import so3
from tdcr_lite.augmentation import AugmentationConfig, ReferenceAugmenter, augment

B, T = 4000, 300


@pytest.fixture(scope="module")
def straight_base():
    """A base that moves along x at 1 mm/step with a slowly turning orientation (B, 1 + T, 6)."""
    t = torch.arange(T + 1, dtype=torch.float64)
    base = torch.zeros(B, T + 1, 6, dtype=torch.float64)
    base[..., 0] = 100 + t
    base[..., 2] = 500.0
    base[..., 3] = 0.3 + 0.001 * t
    return base


@pytest.fixture(scope="module")
def sample(straight_base):
    return augment(straight_base, AugmentationConfig(), seed=0)


def _uniform_ks(x, lo, hi):
    """Kolmogorov-Smirnov distance of samples x to U(lo, hi)."""
    x = np.sort(np.asarray(x))
    cdf = (x - lo) / (hi - lo)
    n = len(x)
    return max(np.max(np.arange(1, n + 1) / n - cdf), np.max(cdf - np.arange(n) / n))


def test_bias_within_bounds_and_uniform(sample):
    _, parts = sample
    bias = parts["bias"][:, 0].numpy()  # constant over the window
    assert np.allclose(parts["bias"].numpy(), bias[:, None, :])
    for d, a in enumerate([20.0, 20.0, 20.0, 0.1, 0.1]):
        assert np.abs(bias[:, d]).max() <= a
        assert _uniform_ks(bias[:, d], -a, a) < 1.63 / math.sqrt(B)  # 1 % critical value of the KS test


def test_sine_amplitude_and_frequency_within_bounds(sample):
    _, parts = sample
    sine = parts["sine"].numpy()  # (B, T, 5)
    amp = np.abs(sine).max(1)
    assert (amp[:, :3] <= 25.0 + 1e-9).all() and (amp[:, 3:] <= 0.1 + 1e-12).all()
    # Frequency: no more than f_max * T cycles, i.e. at most 2 * 0.005 * 300 + 2 sign changes in the window.
    crossings = (np.diff(np.sign(sine), axis=1) != 0).sum(1)
    assert crossings.max() <= 2 * 0.005 * T + 2
    # Amplitudes are U(0, A): over many samples the largest reaches close to A and the mean is near A / 2.
    aug = ReferenceAugmenter(torch.zeros(B, 6, dtype=torch.float64), AugmentationConfig(),
                             torch.Generator().manual_seed(1))
    assert _uniform_ks(aug.amplitude[:, 0].numpy(), 0, 25.0) < 1.63 / math.sqrt(B)
    assert _uniform_ks(aug.cycles_per_step[:, 3].numpy(), 0, 0.005) < 1.63 / math.sqrt(B)
    assert aug.cycles_per_step.max() <= 0.005


def test_random_walk_step_rate_close_to_p_step(sample):
    _, parts = sample
    walk = parts["walk"].numpy()
    jumps = np.diff(np.concatenate([np.zeros((B, 1, 5)), walk], 1), axis=1) != 0
    rate = jumps.mean()
    expected, n = 0.001, jumps.size
    assert abs(rate - expected) < 4 * math.sqrt(expected * (1 - expected) / n)
    sizes = np.abs(np.diff(np.concatenate([np.zeros((B, 1, 5)), walk], 1), axis=1)[jumps.nonzero()])
    assert sizes.max() <= 20.0


def test_mask_fraction_close_to_half(sample, straight_base):
    frames, parts = sample
    base = parts["base"]
    follows = (base[:, -1, 0] != straight_base[:, 0, 0]).numpy()  # x moved: M_x = 1
    assert abs(follows.mean() - 0.5) < 4 * math.sqrt(0.25 / B)
    # Where M = 0 the base is the first pose, exactly.
    held = ~follows
    assert torch.equal(base[held, :, 0], straight_base[held, :1, 0].expand(-1, T))


def test_switched_off_components_are_exactly_absent(straight_base):
    base = straight_base[:200]
    full, parts = augment(base, AugmentationConfig(), seed=3)
    for component in ("bias", "sine", "walk"):
        frames, p = augment(base, AugmentationConfig().without(component), seed=3)
        assert torch.count_nonzero(p[component]) == 0
        others = [c for c in ("bias", "sine", "walk") if c != component]
        for c in others:  # switching one off changes nothing else
            assert torch.equal(p[c], parts[c])
    none, p = augment(base, AugmentationConfig().without("bias", "sine", "walk", "mask"), seed=3)
    assert torch.allclose(none, base[:, 1:], atol=1e-12)  # nothing left: the measured path itself
    with pytest.raises(ValueError, match="unknown augmentation component"):
        AugmentationConfig().without("noise")


def test_frames_never_change_and_chunking_does_not_matter(straight_base):
    base = straight_base[:50]
    cfg = AugmentationConfig(step_probability=0.05)  # many walk steps, to exercise them
    once = ReferenceAugmenter(base[:, 0], cfg, torch.Generator().manual_seed(7))
    once.extend(base[:, 1:])
    sliding = ReferenceAugmenter(base[:, 0], cfg, torch.Generator().manual_seed(7))
    sliding.extend(base[:, 1:51])  # the first 50-step window
    seen = {}
    for t in range(1, T - 50 + 1):
        window = sliding.window(t - 1, 50)
        for k in range(50):  # a frame never changes once generated
            if t - 1 + k in seen:
                assert torch.equal(seen[t - 1 + k], window[:, k])
            seen[t - 1 + k] = window[:, k]
        if t + 50 <= T:
            sliding.extend(base[:, t + 50: t + 51])  # append one frame, the oldest drops out of the window
    # one call or one frame at a time: the same draws, the positions exactly, the rotations to float64 rounding
    assert torch.equal(sliding.frames[..., :3], once.frames[..., :3])
    assert (sliding.frames - once.frames).abs().max() <= 1e-14
    assert all(torch.equal(sliding.components[k], once.components[k]) for k in ("bias", "sine", "walk"))


def test_seeded_runs_repeat_exactly_and_seeds_differ(straight_base):
    a, _ = augment(straight_base[:100], seed=11)
    b, _ = augment(straight_base[:100], seed=11)
    c, _ = augment(straight_base[:100], seed=12)
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_orientation_perturbation_is_a_rotation_valid_near_pi():
    """Near pi, adding to the rotation vector would jump; composing the rotation stays within the bound."""
    start = torch.tensor([[0.0, 0.0, 500.0, math.pi - 0.02, 0.0, 0.0]], dtype=torch.float64).expand(500, 6)
    base = start[:, None].expand(500, 11, 6).clone()
    frames, parts = augment(base, AugmentationConfig(sine_amplitude_rad=0.0).without("walk"), seed=0)
    angle = so3.geodesic_angle(so3.exp(frames[..., 3:]), so3.exp(base[:, 1:, 3:]))
    delta = parts["bias"][..., 3:].norm(dim=-1)
    assert torch.allclose(angle, delta, atol=1e-9)  # the reference is exactly delta away from the base
    assert torch.isfinite(frames).all() and (frames[..., 3:].norm(dim=-1) <= math.pi + 1e-9).all()


def test_bad_config_and_shapes_raise():
    with pytest.raises(ValueError, match="step_probability"):
        AugmentationConfig(step_probability=1.5)
    with pytest.raises(ValueError, match="bias_mm"):
        AugmentationConfig(bias_mm=-1)
    aug = ReferenceAugmenter(torch.zeros(3, 6))
    with pytest.raises(ValueError, match=r"expected \(3, k, 6\)"):
        aug.extend(torch.zeros(2, 5, 6))
    with pytest.raises(IndexError, match="only 0 frames"):
        aug.window(0, 5)
