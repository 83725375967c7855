"""The studies' one statistic: a 95 % percentile bootstrap interval of a mean over training seeds.

    draws = resamples(rng, n)              # (RESAMPLES, n) indices, drawn with replacement
    mean_interval(values, draws)           # [lo, hi]: the 2.5 and 97.5 percentiles of the resampled means

A caller that resamples several statistics of the same seeds passes them the same draws (the seed study does, for
each speed). scipy.stats.bootstrap would do the same with a dependency the package does not otherwise need, and
its own draws would move every stored interval; four lines of numpy keep them.
"""
from __future__ import annotations

import numpy as np

RESAMPLES = 10000  # bootstrap resamples
INTERVAL = (2.5, 97.5)  # percentiles: a 95 % interval


def resamples(rng: np.random.Generator, n: int, count: int = RESAMPLES) -> np.ndarray:
    """(count, n) indices into n values, drawn with replacement."""
    return rng.integers(0, n, (count, n))


def percentile_interval(samples) -> list:
    """[lo, hi] of bootstrap samples (the resampled statistic): its INTERVAL percentiles."""
    return np.percentile(np.asarray(samples, dtype=float), INTERVAL).tolist()


def mean_interval(values, draws: np.ndarray) -> list:
    """The percentile interval of the mean of values (n,) over the resamples draws (R, n)."""
    return percentile_interval(np.asarray(values, dtype=float)[draws].mean(1))
