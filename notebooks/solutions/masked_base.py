"""Reference solution of notebook 03's first exercise: the mixing mask."""
import torch


def masked_base(aug, base):
    masked = base.clone()
    # M_d = 1 (True): follow the measured path; M_d = 0: hold the first pose T_t. Only x, y, z, rx, ry are masked.
    masked[..., :5] = torch.where(aug.mask[:, None], base[..., :5], aug.start[:, None, :5])
    return masked
