"""Run-time settings shared by the command line, the notebooks and the tests (no global state is kept here)."""
from __future__ import annotations

import copy
import logging
import os
import sys

import torch

EVAL_DTYPE = torch.float64  # every evaluation: closed loops on the robot, the surrogate as estimator or plant, the MPC


FAST_ENV = "TDCR_FAST"  # set to 1 to make every notebook run its tiny configuration (the main job has none)


SWITCH_VALUES = {"": False, "0": False, "1": True}  # what an on/off environment variable may hold (unset: off)


def switch(name: str) -> bool:
    """An on/off environment variable: 1 on; 0, empty or unset off. Any other value raises ValueError naming the
    variable, so a typo (off, n, yes) never turns a switch the wrong way."""
    text = os.environ.get(name, "").strip()
    if text not in SWITCH_VALUES:
        raise ValueError(f"{name}={text!r}: expected 1 (on) or 0 (off)")
    return SWITCH_VALUES[text]


def fast_mode() -> bool:
    """True when the environment asks for the tiny configuration (CI, quick checks): TDCR_FAST=1."""
    return switch(FAST_ENV)


LOGGERS = ("tdcr_lite", "studies", "research", "__main__")  # whose progress messages a command shows


class _Stdout(logging.StreamHandler):
    """A handler that writes to whatever sys.stdout is at the time (a test's capture, a notebook's cell)."""

    def __init__(self):
        super().__init__(sys.stdout)
        self.setFormatter(logging.Formatter("%(message)s"))

    @property
    def stream(self):
        return sys.stdout

    @stream.setter
    def stream(self, value):  # StreamHandler sets it once; the property reads sys.stdout instead
        pass


def show_progress(loggers=LOGGERS) -> None:
    """Show the progress messages (INFO) of the package, the studies and the research scripts on stdout, one line
    each, as a command's output. Modules log through `logging.getLogger(__name__)`; nothing is shown until a
    command (or a user) asks for it. Calling it again adds nothing."""
    for name in loggers:
        logger = logging.getLogger(name)
        if not any(isinstance(h, _Stdout) for h in logger.handlers):
            logger.addHandler(_Stdout())
        logger.setLevel(logging.INFO)


MAX_THREADS = 256  # more torch threads than any machine this runs on has cores


def configure_threads(n: int | None = None) -> int:
    """Set torch's intra-op threads (default 1: on a busy 2-core machine 2 threads were 10-100x slower)."""
    name = "threads"
    if n is None:
        name, text = "TDCR_THREADS", os.environ.get("TDCR_THREADS", "1")
        try:
            n = int(text)
        except ValueError:
            raise ValueError(f"TDCR_THREADS: expected an integer from 1 to {MAX_THREADS}, got {text!r}") from None
    n = int(n)
    if not 1 <= n <= MAX_THREADS:
        raise ValueError(f"{name}: expected an integer from 1 to {MAX_THREADS}, got {n}")
    torch.set_num_threads(n)
    return n


def for_evaluation(model: torch.nn.Module) -> torch.nn.Module:
    """A float64 copy of a trained model in eval mode without parameter gradients (the model itself is untouched).

    Models train in float32 and keep their weights as trained; every float32 number is a float64 number, so the
    copy computes the same function, rounded in float64. Why: a closed loop (policy, estimator and robot over an
    8 s hold and the run) amplifies rounding, and float32 matrix products round differently on different CPU
    kernel paths (AVX2, AVX-512, the portable one), which moved Table I's runs by up to 0.4 mm between machines;
    in float64 they move by 1e-7 mm (`evaluation.CROSS_KERNEL_SPREAD_MM`).
    """
    model = copy.deepcopy(model).to(EVAL_DTYPE).eval()
    model.requires_grad_(False)
    return model


def kernels() -> dict:
    """What this process computes with: torch's CPU kernel path (AVX512, AVX2, DEFAULT, ...) and MKL's
    reproducibility branch (MKL_CBWR, empty when unset), for the run record."""
    return {"torch_kernels": torch.backends.cpu.get_cpu_capability(), "mkl_cbwr": os.environ.get("MKL_CBWR", "")}


def end_with_parent(parent_pid: int, every_s: float = 0.5) -> None:
    """Make this process end within every_s seconds of its parent process `parent_pid` ending, however it ends
    (SIGKILL included): a daemon thread polls the parent's id. Why: a worker process of a killed main job would
    otherwise keep writing into its outputs without their lock, then hang on a pipe nobody reads."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(every_s)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="end-with-parent").start()
