"""Checkpoints of trained models: atomic save, validated load.

A checkpoint is one `torch.save` file holding a plain dictionary

    {"format": str, "format_version": int, "config": dict, "normalization": dict,
     "state_dict": {name: tensor}, "sha256": hex digest of state_dict, "train_state": dict | None, "meta": dict}

loaded with `torch.load(weights_only=True)` (no arbitrary pickled code). The digest detects a file whose weights
were modified or damaged; a truncated file fails to unpack; either way the error names the file.
"""
from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import torch

from .atomic import atomic_write


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable, of another kind or version, or does not match its digest."""


def state_digest(state_dict: dict) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of every tensor, in name order."""
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def save(path, payload: dict) -> Path:
    """Write payload atomically, adding the state_dict digest."""
    payload = dict(payload)
    payload["state_dict"] = {k: v.detach().cpu() for k, v in payload["state_dict"].items()}
    payload["sha256"] = state_digest(payload["state_dict"])
    with atomic_write(path, "wb") as f:
        torch.save(payload, f)
    return Path(path)


def load(path, expected_format: str, expected_version: int) -> dict:
    """Load and validate a checkpoint; raises CheckpointError naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file not found")
    try:
        with warnings.catch_warnings():  # torch's own advice (load with weights_only=False) is not for this file
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError, ... for damaged files
        raise CheckpointError(f"{path}: unreadable checkpoint: truncated, corrupt or not a tdcr_lite checkpoint "
                              f"({type(exc).__name__})") from None
    if not isinstance(payload, dict) or "format" not in payload:
        raise CheckpointError(f"{path}: not a tdcr_lite checkpoint")
    if payload["format"] != expected_format:
        raise CheckpointError(f"{path}: holds a {payload['format']!r}, expected a {expected_format!r}")
    if payload.get("format_version") != expected_version:
        raise CheckpointError(
            f"{path}: format_version {payload.get('format_version')!r}; this tdcr_lite reads version {expected_version}"
        )
    for field, kind in (("config", dict), ("state_dict", dict), ("meta", dict)):  # the schema, before any use
        if not isinstance(payload.get(field), kind):
            raise CheckpointError(f"{path}: field {field!r} is {type(payload.get(field)).__name__}; expected a "
                                  f"{kind.__name__}")
    if not all(isinstance(v, torch.Tensor) for v in payload["state_dict"].values()):
        raise CheckpointError(f"{path}: state_dict holds something other than tensors")
    if payload.get("sha256") != state_digest(payload.get("state_dict", {})):
        raise CheckpointError(f"{path}: weights do not match their SHA-256 digest (file modified or corrupt)")
    return payload


def fit_weights(path, model, state_dict: dict, config) -> None:
    """Load state_dict into model; weights of other shapes or names raise CheckpointError naming the file and the
    config they were expected to fit."""
    try:
        model.load_state_dict(state_dict)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit config {config}: {exc}") from exc


def training_state(iteration: int, best: float, history: dict, configs: dict, optimiser, schedule, rng,
                   provenance: dict | None = None) -> dict:
    """Everything a resumed run needs beside the weights: progress, optimiser, schedule and RNG states, and the
    provenance {what: digest} of its inputs (the dataset; for a policy, the frozen surrogate)."""
    return {"iteration": iteration, "best": best, "history": history, "configs": configs,
            "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
            "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
            "provenance": dict(provenance or {})}


def restore_training(path, payload: dict, configs: dict, model, optimiser, schedule, rng,
                     provenance: dict | None = None) -> tuple[int, float, dict]:
    """Load a saved training state into model, optimiser, schedule and RNGs; refuse one of another configuration
    or made from other inputs (a digest in `provenance` that differs from the saved one; states saved before
    provenance was recorded have none and are accepted).

    Returns (iteration, best validation value, history)."""
    ts = payload.get("train_state") or {}
    if ts.get("configs") != configs:
        raise CheckpointError(f"{path}: was made with another model or training configuration; "
                              "delete it, or start afresh (--no-resume; resume=False in Python)")
    saved = ts.get("provenance") or {}
    for what, digest in (provenance or {}).items():
        if what in saved and saved[what] != digest:
            raise CheckpointError(f"{path}: was trained on another {what} (sha256 {saved[what][:12]}..., this one "
                                  f"{digest[:12]}...); delete it, or start afresh (--no-resume; resume=False in Python)")
    model.load_state_dict(payload["state_dict"])
    optimiser.load_state_dict(ts["optimiser"])
    schedule.load_state_dict(ts["schedule"])
    rng.bit_generator.state = ts["numpy_rng"]
    torch.set_rng_state(ts["torch_rng"])
    return ts["iteration"], ts["best"], ts["history"]
