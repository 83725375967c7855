"""Reference solution of notebook 03's exercise: the position of one augmented frame."""
import math

import torch


def augmented_position(aug, base_i, i, walk_i):
    mixed = torch.where(aug.mask[:, :3], base_i[:, :3], aug.start[:, :3])  # M_d: path, or the first pose
    sine = aug.amplitude[:, :3] * torch.sin(2 * math.pi * aug.cycles_per_step[:, :3] * i + aug.phase[:, :3])
    return mixed + aug.bias[:, :3] + sine + walk_i[:, :3]  # T* = T^base + bias + sine + walk
