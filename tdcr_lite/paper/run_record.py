"""The main job's run record (untracked, build/run_record.json): what ran, which code, when and how long; nothing
of it goes into figures/, so an unchanged checkout reproduces those byte for byte."""
from __future__ import annotations

import time
from pathlib import Path

from .. import __version__
from ..atomic import write_json


def code_version() -> str:
    """The package version and, when run from a git checkout, its commit, with '.dirty' when the package's own
    files differ from that commit (no network: local git calls)."""
    import subprocess

    here = Path(__file__).resolve().parents[1]  # the package
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=here, timeout=10).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                                 capture_output=True, text=True, cwd=here, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, changed = "", ""
    if not commit:
        return __version__
    return f"{__version__}+{commit}" + (".dirty" if changed else "")


def write(results: dict, path, seconds: float, stages: dict, training: dict | None) -> dict:
    """The run record (untracked): the code version, when, how long each stage took (s), and after a retrain the
    training records (iterations, seconds, best iteration of each model)."""
    from ..runtime import kernels

    record = {"command": "tdcr-lite reproduce" + (" --retrain" if training is not None else ""),
              "code_version": code_version(), "training": training,
              "kernels": kernels(),
              "finished": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "seconds": seconds, "stages_s": stages,
              "dataset_regenerate_s": results["dataset"]["regenerate_s"],
              **{f"dataset_{k}": results["dataset"][k] for k in ("max_abs_difference", "encoder_flip_rows",
                                                                  "flip_sessions")},
              **{f"{name}_timings": results[name].get("timings") for name in ("table1", "setpoint_hold", "sweeps")}}
    write_json(path, record)
    return record
