"""Atomic file writes: write to a temporary file in the target folder, fsync, then rename over the target.

An interrupted write leaves the previous file (or none), never a half-written one. JSON files hold their floats
rounded to STORED_DIGITS significant digits, so that a number that repeats across CPUs to float64 rounding is
stored with the same bytes on every machine.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb"):
    """Context manager yielding a file object; on success the file replaces `path` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


STORED_DIGITS = 9  # significant digits of every float in a stored JSON file
STORED_RELATIVE = 0.5 * 10.0 ** (1 - STORED_DIGITS)  # the largest relative change that rounding makes


def rounded(obj, digits: int | None = None):
    """obj with every float (in dicts, lists and tuples, at any depth) rounded to `digits` (default
    STORED_DIGITS) significant digits; NaN and infinities as they are."""
    digits = STORED_DIGITS if digits is None else digits
    if isinstance(obj, float):
        return float(f"{obj:.{digits}g}") if math.isfinite(obj) else obj
    if isinstance(obj, dict):
        return {k: rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [rounded(v, digits) for v in obj]
    return obj


def write_json(path, obj) -> Path:
    """obj as JSON (sorted keys, floats `rounded`), written atomically."""
    with atomic_write(path, "w") as f:
        json.dump(rounded(obj), f, indent=2, sort_keys=True)
        f.write("\n")
    return Path(path)


def save_figure(fig, path, dpi: int = 110) -> Path:
    suffix = Path(path).suffix.lstrip(".") or "png"
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=suffix, dpi=dpi)
    return Path(path)
