"""Run-time settings shared by the command line, the notebooks and the tests (no global state is kept here)."""
from __future__ import annotations

import copy
import os

import torch

EVAL_DTYPE = torch.float64  # every evaluation: closed loops on the robot, the surrogate as estimator or plant, the MPC

# The same kernels on every x86-64 CPU. torch picks its kernels by the processor (AVX-512, AVX2, or portable) and
# MKL its matrix products by processor and vendor; their results differ in the last bits, and a closed loop
# amplifies that. Most runs move by 1e-9 relative, but a few (the small-N_r sweep policies) are chaotic and move
# by up to 2 % (`python benchmarks/cross_kernel.py`). So tdcr_lite asks both for their portable code paths:
# torch's `default` kernels and MKL's COMPATIBLE branch (the one MKL makes reproducible across vendors). Cost,
# measured here: evaluation 1.5x, float32 training 1.7x slower. TDCR_NATIVE_KERNELS=1 keeps the native ones.
PORTABLE_KERNELS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}
NATIVE_KERNELS_ENV = "TDCR_NATIVE_KERNELS"

FAST_ENV = "TDCR_FAST"  # set to 1 to make every notebook run its tiny configuration (the main job has none)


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


def for_evaluation(model: torch.nn.Module) -> torch.nn.Module:
    """A float64 copy of a trained model in eval mode without parameter gradients (the model itself is untouched).

    Models train in float32 and keep their weights as trained; every float32 number is a float64 number, so the
    copy computes the same function, rounded in float64. Why: a closed loop (policy, estimator and robot over an
    8 s hold and the run) amplifies rounding, and float32 matrix products round differently on different CPU
    kernel paths (AVX2, AVX-512, the portable one), which moved Table I's runs by up to 0.4 mm between machines.
    """
    model = copy.deepcopy(model).to(EVAL_DTYPE).eval()
    model.requires_grad_(False)
    return model


def pin_portable_kernels() -> None:
    """Ask torch and MKL for their portable kernels (PORTABLE_KERNELS) in this process and the ones it starts,
    unless TDCR_NATIVE_KERNELS=1. Both read the setting when they first compute, so this runs when tdcr_lite is
    imported; `kernels()` tells whether it took effect."""
    if os.environ.get(NATIVE_KERNELS_ENV, "0").strip().lower() in ("", "0", "false", "no"):
        os.environ.update(PORTABLE_KERNELS)


def kernels() -> dict:
    """What this process computes with: torch's kernel path, MKL's branch setting, and whether they are the
    portable ones (False when torch computed before tdcr_lite was imported, or with TDCR_NATIVE_KERNELS=1)."""
    capability = torch.backends.cpu.get_cpu_capability()
    return {"torch_kernels": capability, "mkl_cbwr": os.environ.get("MKL_CBWR", ""),
            "portable": capability == "DEFAULT" and os.environ.get("MKL_CBWR") == PORTABLE_KERNELS["MKL_CBWR"]}
