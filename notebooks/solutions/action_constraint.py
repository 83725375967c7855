"""Reference solution of notebook 00's exercise: the action constraint."""
import torch


def action_constraint(a, max_speed_mm_s):
    groups = a.unflatten(-1, (3, 3))  # three sections, three tendons each
    centred = (groups - groups.mean(-1, keepdim=True)).flatten(-2)  # antagonistic: each group sums to zero
    peak = centred.abs().amax(-1, keepdim=True)
    return centred / torch.clamp(peak / max_speed_mm_s, min=1.0)  # uniform rescale, only ever shrinks
