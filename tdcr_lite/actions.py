"""The action constraint every controller uses, and action validation.

An action is a vector of commanded motor velocities a (..., 9), mm/s, in three groups of three (one group per
section). The authors' constraint, applied after every controller step:

    1. subtract the mean inside each group of three (antagonistic tendons: each group's velocities sum to 0),
    2. rescale the whole 9-vector uniformly so that max_j |a_j| <= a_max (4*pi mm/s by default).

It is idempotent, differentiable, and keeps the direction of the group-centred command.
"""
from __future__ import annotations

import math

import torch

from .kinematics import N_TENDONS, TENDONS_PER_SECTION

MAX_MOTOR_SPEED_MM_S = 4.0 * math.pi


def constrain_action(action: torch.Tensor, max_speed_mm_s: float = MAX_MOTOR_SPEED_MM_S) -> torch.Tensor:
    """Zero mean per group of three, then uniform rescale to max |a| <= max_speed_mm_s. (..., 9) -> (..., 9), mm/s."""
    grouped = action.unflatten(-1, (-1, TENDONS_PER_SECTION))
    centred = (grouped - grouped.mean(-1, keepdim=True)).flatten(-2)
    peak = centred.abs().amax(-1, keepdim=True)
    scale = torch.clamp(peak / max_speed_mm_s, min=1.0)  # only ever shrinks
    return centred / scale


def check_action(action, batch_size: int, dtype: torch.dtype, device) -> torch.Tensor:
    """Validate a commanded action and return it as a tensor (batch_size, 9) mm/s, or raise ValueError."""
    if not isinstance(action, torch.Tensor):
        try:
            action = torch.as_tensor(action)
        except Exception as exc:  # a string, a ragged list, ...
            raise ValueError(f"action: expected an array of motor velocities (mm/s), got {type(action).__name__}") from exc
    if action.shape != (batch_size, N_TENDONS):
        raise ValueError(
            f"action: expected shape ({batch_size}, {N_TENDONS}) (batch, motors) in mm/s, got {tuple(action.shape)}"
        )
    if not (action.is_floating_point() or action.dtype in (torch.int32, torch.int64)):
        raise ValueError(f"action: expected real motor velocities (mm/s), got dtype {action.dtype}")
    action = action.to(dtype=dtype, device=device)
    finite = torch.isfinite(action)
    if not bool(finite.all()):
        bad = (~finite).any(-1).nonzero().flatten().tolist()
        raise ValueError(f"action: NaN or inf motor velocity for robot(s) {bad[:10]} of the batch")
    return action
