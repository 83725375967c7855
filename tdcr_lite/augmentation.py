"""Reference augmentation (section III): what the policy is asked to recover from during training.

For a training window starting at row t of the data, the base is the *measured* future poses T_{t+i} (not a
commanded reference). Per sample, and per perturbed dimension d (position x, y, z in mm; rotation-vector x, y
in rad), when the rollout starts:

    bias            delta^bias_d ~ U(-A_b, A_b)
    harmonic        delta^sine_{t+i,d} = A_d sin(2 pi f_d i + phi_d),  A_d ~ U(0, A_s,max), f_d ~ U(0, f_max),
                    phi_d ~ U(0, 2 pi), i the integer step index (f in cycles per step: 0.25 Hz at 50 Hz = 0.005)
    random walk     delta^step_{t+i,d} = sum_{k <= i} m_k w_k,  m_k ~ Bernoulli(p_step), w_k ~ U(-A_w, A_w)
    mixing mask     M_d ~ Bernoulli(0.5):  T^base_{t+i,d} = M_d T_{t+i,d} + (1 - M_d) T_{t,d}  (path or first pose)
    reference       T*_{t+i} = T^base_{t+i} + delta^bias + delta^sine_{t+i} + delta^step_{t+i}

Orientation. As the authors do, only rotation-vector x and y are perturbed and masked. The perturbation is not
added to the rotation vector: it is applied as a rotation, R* = Exp((delta_x, delta_y, 0)) R^base, and the
reference is stored as Log(R*). A sum of rotation vectors is not a rotation composition and misbehaves where the
vector wraps (angles near pi); the composition is a proper rotation for any base and any perturbation size, and
for small angles it agrees with the sum to first order. (The authors also set rotation-vector z to 0; here the
base keeps its z component, since this robot's z component is not zero.)

Consistency. `ReferenceAugmenter` draws the per-sample parameters once, at the start of a rollout, and then
generates frames strictly in order, one random-walk draw per frame: a frame, once generated, never changes,
and generating frames in one call or in many gives the same values (the same draws; the rotations agree to
float64 rounding, a few 1e-16, since torch vectorises them differently over different shapes). `window(t, n)`
slides over them.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch

from . import so3

N_PERTURBED = 5  # position x, y, z and rotation-vector x, y
POSITION_DIMS = (0, 1, 2)
ROTATION_DIMS = (3, 4)


@dataclass(frozen=True)
class AugmentationConfig:
    """Section III's parameters; defaults are the paper's values (section IV-A)."""

    bias_mm: float = 20.0  # A_b for position, mm
    bias_rad: float = 0.1  # A_b for orientation, rad
    sine_amplitude_mm: float = 25.0  # A_s,max for position, mm
    sine_amplitude_rad: float = 0.1  # A_s,max for orientation, rad
    sine_max_hz: float = 0.25  # f_max, Hz
    rate_hz: float = 50.0  # control rate that turns f_max into cycles per step
    step_probability: float = 0.001  # p_step, per step and dimension
    step_mm: float = 20.0  # A_w for position, mm
    step_rad: float = 0.1  # A_w for orientation, rad
    mask_probability: float = 0.5  # P(M_d = 1): follow the time-varying path in dimension d
    use_bias: bool = True  # add the constant offset delta^bias
    use_sine: bool = True  # add the harmonic delta^sine
    use_walk: bool = True  # add the random walk delta^step
    use_mask: bool = True  # False: always follow the path (M = 1)
    shared_mask: bool = False  # True: one mask for the whole batch, as the authors' code does

    def __post_init__(self):
        for name in ("bias_mm", "bias_rad", "sine_amplitude_mm", "sine_amplitude_rad", "sine_max_hz", "step_mm",
                     "step_rad"):
            if getattr(self, name) < 0:
                raise ValueError(f"AugmentationConfig.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("step_probability", "mask_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"AugmentationConfig.{name} must be in [0, 1], got {getattr(self, name)}")
        if self.rate_hz <= 0:
            raise ValueError("AugmentationConfig.rate_hz must be positive")

    @property
    def max_cycles_per_step(self) -> float:
        return self.sine_max_hz / self.rate_hz

    def scale(self, kind: str) -> torch.Tensor:
        """Per-dimension amplitudes (5,) of 'bias', 'sine' or 'step': mm for position, rad for orientation."""
        mm, rad = {"bias": (self.bias_mm, self.bias_rad), "sine": (self.sine_amplitude_mm, self.sine_amplitude_rad),
                   "step": (self.step_mm, self.step_rad)}[kind]
        return torch.tensor([mm, mm, mm, rad, rad], dtype=torch.float64)

    def without(self, *components: str) -> "AugmentationConfig":
        """A copy with components switched off: any of 'bias', 'sine', 'walk', 'mask' (for ablations)."""
        d = asdict(self)
        for c in components:
            if f"use_{c}" not in d:
                raise ValueError(f"unknown augmentation component {c!r}; expected bias, sine, walk or mask")
            d[f"use_{c}"] = False
        return AugmentationConfig(**d)


def random_walk(uniform: torch.Tensor, step_probability: float, step_scale: torch.Tensor,
                walk_before: torch.Tensor) -> torch.Tensor:
    """The masked random walk of eq. (13) over k new frames, from its uniform draws.

    uniform (k, 2, B, 5) in [0, 1): per frame, [0] decides the jump (m_k = 1 below step_probability), [1] its size
    w_k = (2 u - 1) A with A = step_scale (5,) (mm for x, y, z, rad for rx, ry). walk_before (B, 5): the walk
    before these frames. Returns its value after each frame, (B, k, 5)."""
    jump = uniform[:, 0] < step_probability
    size = (2 * uniform[:, 1] - 1) * step_scale
    walks = torch.cumsum(torch.cat([walk_before[None], jump * size]), 0)  # walk before, then after each frame
    return walks[1:].transpose(0, 1)


class ReferenceAugmenter:
    """Augmented references for a batch of rollouts, generated frame by frame.

    start: (B, 6) the first pose T_t of each window (position mm, rotation vector rad).
    Call `extend(base)` with the next measured poses (B, k, 6), in order; it returns the k augmented frames
    and stores them. `frames` holds everything generated so far, (B, n, 6); `components` the parts of it.
    """

    def __init__(self, start: torch.Tensor, config: AugmentationConfig = AugmentationConfig(),
                 generator: torch.Generator | None = None):
        if start.ndim != 2 or start.shape[-1] != 6:
            raise ValueError(f"start: expected (batch, 6) poses (mm, rad), got {tuple(start.shape)}")
        self.config = config
        self.start = start.double()
        self.generator = generator if generator is not None else torch.Generator(device=start.device).manual_seed(0)
        B, dev, g = start.shape[0], start.device, self.generator
        u = lambda *shape: torch.rand(*shape, generator=g, device=dev, dtype=torch.float64)  # noqa: E731
        # Per-sample parameters, drawn once (always drawn, so switching a component off changes nothing else).
        self.bias = (2 * u(B, N_PERTURBED) - 1) * config.scale("bias").to(dev)
        self.amplitude = u(B, N_PERTURBED) * config.scale("sine").to(dev)
        self.cycles_per_step = u(B, N_PERTURBED) * config.max_cycles_per_step
        self.phase = u(B, N_PERTURBED) * 2 * math.pi
        mask_draw = u(1 if config.shared_mask else B, N_PERTURBED).expand(B, N_PERTURBED)
        self.mask = (mask_draw < config.mask_probability) if config.use_mask else torch.ones(B, N_PERTURBED, dtype=torch.bool, device=dev)
        self.walk = torch.zeros(B, N_PERTURBED, dtype=torch.float64, device=dev)
        self.step_index = 0  # i of the last generated frame (the first frame has i = 1)
        self._frames, self._parts = [], {"base": [], "bias": [], "sine": [], "walk": []}

    @torch.no_grad()  # references are data, not part of the graph
    def extend(self, base: torch.Tensor) -> torch.Tensor:
        """Generate the next k frames from the measured poses base (B, k, 6). Returns them, (B, k, 6).

        Frame i (counted from 1 over all calls) is computed from its own draws only, so the k frames are built
        at once; the random walk's draws are taken in frame order (jump, then size, per frame)."""
        cfg, g = self.config, self.generator
        if base.ndim != 3 or base.shape[0] != self.start.shape[0] or base.shape[-1] != 6:
            raise ValueError(f"base: expected ({self.start.shape[0]}, k, 6) poses, got {tuple(base.shape)}")
        base = base.double()
        n_frames, dev = base.shape[1], base.device
        i = torch.arange(self.step_index + 1, self.step_index + n_frames + 1, dtype=torch.float64, device=dev)
        self.step_index += n_frames
        # Random walk: one Bernoulli mask and one magnitude per dimension and frame, always drawn.
        draws = torch.rand(n_frames, 2, *self.walk.shape, generator=g, device=dev, dtype=torch.float64)
        walks = random_walk(draws, cfg.step_probability, cfg.scale("step").to(dev), self.walk)  # (B, k, 5)
        self.walk = walks[:, -1]
        mixed = base.clone()  # mixing mask: path or first pose, per perturbed dimension
        mixed[..., :5] = torch.where(self.mask[:, None], base[..., :5], self.start[:, None, :5])
        zeros = torch.zeros_like(walks)
        bias = self.bias[:, None].expand_as(walks) if cfg.use_bias else zeros
        sine = (self.amplitude[:, None] * torch.sin(2 * math.pi * self.cycles_per_step[:, None] * i[:, None]
                                                    + self.phase[:, None])) if cfg.use_sine else zeros
        walk = walks if cfg.use_walk else zeros
        delta = bias + sine + walk  # the perturbations of eq. (11)-(13), summed
        position = mixed[..., :3] + delta[..., :3]
        rot_delta = torch.cat([delta[..., 3:], torch.zeros_like(delta[..., :1])], -1)
        rotation = so3.log(so3.exp(rot_delta) @ so3.exp(mixed[..., 3:]))
        frames = torch.cat([position, rotation], -1)
        for name, value in (("base", mixed), ("bias", bias), ("sine", sine), ("walk", walk)):
            self._parts[name].append(value)
        self._frames.append(frames)
        return frames

    @property
    def frames(self) -> torch.Tensor:
        """All frames generated so far, (B, n, 6)."""
        if not self._frames:
            return self.start.new_zeros(self.start.shape[0], 0, 6)
        if len(self._frames) > 1:
            self._frames = [torch.cat(self._frames, 1)]  # keep one tensor: windows are cheap slices
        return self._frames[0]

    @property
    def components(self) -> dict:
        """'base' (B, n, 6), the masked base; 'bias', 'sine', 'walk' (B, n, 5) in mm and rad."""
        if not self._parts["base"]:
            raise ValueError("no frames generated yet: call extend() first")
        return {k: torch.cat(v, 1) for k, v in self._parts.items()}

    def window(self, t: int, length: int) -> torch.Tensor:
        """Frames t .. t + length - 1 (0-based), the look-ahead window r_t. (B, length, 6)."""
        frames = self.frames
        if t < 0 or t + length > frames.shape[1]:
            raise IndexError(f"window({t}, {length}): only {frames.shape[1]} frames generated")
        return frames[:, t:t + length]


def augment(base: torch.Tensor, config: AugmentationConfig = AugmentationConfig(), seed: int = 0) -> tuple[torch.Tensor, dict]:
    """Augment whole windows at once. base (B, 1 + T, 6): the first pose T_t, then T_{t+1} .. T_{t+T}.

    Returns the augmented frames (B, T, 6) and their components (see `ReferenceAugmenter.components`).
    """
    aug = ReferenceAugmenter(base[:, 0], config, torch.Generator(device=base.device).manual_seed(seed))
    frames = aug.extend(base[:, 1:])
    return frames, aug.components
