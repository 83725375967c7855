"""Run-time settings shared by the command line, the notebooks and the tests (no global state is kept here)."""
from __future__ import annotations

import os

import torch

FAST_ENV = "TDCR_FAST"  # set to 1 to make every notebook and the main job run their tiny configuration


def fast_mode() -> bool:
    """True when the environment asks for the tiny configuration (CI, quick checks)."""
    return os.environ.get(FAST_ENV, "0").strip().lower() not in ("", "0", "false", "no")


def configure_threads(n: int | None = None) -> int:
    """Set torch's intra-op threads (default 1: on a busy 2-core machine 2 threads were 10-100x slower)."""
    n = int(os.environ.get("TDCR_THREADS", 1)) if n is None else int(n)
    if n < 1:
        raise ValueError(f"threads: expected a positive integer, got {n}")
    torch.set_num_threads(n)
    return n
