"""Atomic file writes: write to a temporary file in the target folder, fsync, then rename over the target.

An interrupted write leaves the previous file (or none), never a half-written one. JSON files hold their floats
rounded to STORED_DIGITS significant digits, and a rerun whose numbers repeat the stored ones (`write_json`'s
`repeats`) keeps the stored file, so that a number that repeats across CPUs is stored with the same bytes on every
machine.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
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


class OutputBusy(ValueError):
    """Another process is writing the same output file (`exclusive`)."""


@contextlib.contextmanager
def exclusive(path, folder: bool = False):
    """Hold output file `path` for one writer (a training and its checkpoints; with folder=True, the folder `path`
    and every file in it, as the main job writes figures/): while held, another process asking for it gets
    OutputBusy naming the path, and the temporary files an interrupted write left (`.NAME.*.tmp`, or every
    `.*.tmp` in the folder, from a killed process) are removed. The lock (an flock on `.NAME.lock`, gone afterwards) is
    released when the holder exits, however it exits; where flock does not exist (Windows) there is none."""
    try:
        import fcntl
    except ImportError:  # no advisory locks: one writer is the user's to ensure
        yield
        return
    path = Path(path)
    if folder:
        path.mkdir(parents=True, exist_ok=True)
        lock = path / ".folder.lock"
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = path.with_name(f".{path.name}.lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputBusy(f"{path}: another process is writing it (lock {lock.name}); wait for it, or write to "
                             "another file") from None
        if not lock.exists() or os.stat(lock).st_ino != os.fstat(fd).st_ino:  # its holder removed it meanwhile
            raise OutputBusy(f"{path}: another process was writing it just now; run again")
        left = os.read(fd, 64).decode(errors="replace").strip()
        if left:  # a holder that ended without removing its lock (killed): flock has released it
            logging.getLogger(__name__).warning(f"{path}: took over the lock {lock.name} that process {left} left "
                                                "behind when it ended")
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        patterns = ([".*.tmp"] if folder else [f".{path.name}.*.tmp", f".{path.with_suffix('').name}.last.pt.*.tmp"])
        for pattern in patterns:  # a killed writer's (none runs: the lock is held)
            for stale in (path if folder else path.parent).glob(pattern):
                stale.unlink(missing_ok=True)
        yield
    finally:
        if lock.exists() and os.stat(lock).st_ino == os.fstat(fd).st_ino:
            lock.unlink(missing_ok=True)  # removed while held: a later writer makes its own
        os.close(fd)


STORED_DIGITS = 6  # significant digits of every float in a stored JSON file: far coarser than what moves across
#   CPUs (9e-9 relative, `evaluation.CROSS_KERNEL_SPREAD_MM`), so a rounding flip is rare (about 1 in 10^5 numbers)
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


def _repeats(stored, live, repeats, key_path: tuple) -> bool:
    """Whether JSON tree `live` repeats `stored`: the same keys, strings, integers and booleans, and every float
    pair passing repeats(key_path, stored, live)."""
    if isinstance(stored, dict) and isinstance(live, dict):
        return stored.keys() == live.keys() and all(_repeats(stored[k], live[k], repeats, key_path + (k,))
                                                    for k in stored)
    if isinstance(stored, list) and isinstance(live, list):
        return len(stored) == len(live) and all(_repeats(a, b, repeats, key_path + (i,))
                                                for i, (a, b) in enumerate(zip(stored, live)))
    if type(stored) is float and type(live) is float:
        if not (math.isfinite(stored) and math.isfinite(live)):
            return stored == live or (math.isnan(stored) and math.isnan(live))
        return bool(repeats(key_path, stored, live))
    return type(stored) is type(live) and stored == live


def _kept(stored, live, repeats, key_path: tuple):
    """live with every float that repeats its stored counterpart (the same key path, `_repeats`) replaced by it."""
    if isinstance(stored, dict) and isinstance(live, dict):
        return {k: _kept(stored[k], v, repeats, key_path + (k,)) if k in stored else v for k, v in live.items()}
    if isinstance(stored, list) and isinstance(live, list) and len(stored) == len(live):
        return [_kept(a, b, repeats, key_path + (i,)) for i, (a, b) in enumerate(zip(stored, live))]
    if type(stored) is float and type(live) is float and _repeats(stored, live, repeats, key_path):
        return stored
    return live


def write_json(path, obj, repeats=None) -> bool:
    """obj as JSON (sorted keys, floats `rounded`), written atomically. With repeats (a function (key path,
    stored float, live float) -> bool), each float of obj that repeats the file already there at its key path
    keeps the stored value, and a file that obj repeats whole (the same keys, strings, integers and booleans) is
    not written again. Why: a rerun on another CPU moves numbers by float64 rounding, and rounding to
    STORED_DIGITS alone would flip a last digit now and then; kept, the stored bytes (and the figures stamped with
    them) stay, also when a report gains new entries. Returns True when the file was written."""
    path = Path(path)
    if repeats is not None and path.is_file():
        try:
            stored = json.loads(path.read_text())
        except (OSError, ValueError):
            stored = None  # unreadable: rewritten
        live = json.loads(json.dumps(obj, sort_keys=True))  # as JSON holds it: tuples as lists, keys as strings
        if stored is not None and _repeats(stored, live, repeats, ()):
            return False
        if stored is not None:
            obj = _kept(stored, live, repeats, ())
    with atomic_write(path, "w") as f:
        json.dump(rounded(obj), f, indent=2, sort_keys=True)
        f.write("\n")
    return True


class StoredFileError(ValueError):
    """A stored file that cannot be read as the JSON file it should be (truncated, damaged, of another kind)."""


def read_json(path):
    """A stored JSON file's tree: what a table drawn from a kept file must show (`write_json`). A file that is not
    valid JSON raises StoredFileError naming it; a missing one FileNotFoundError."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StoredFileError(f"{path}: not a readable JSON file (truncated or damaged: {exc}); restore it (git "
                              "checkout) or rerun the command that writes it") from None
    except IsADirectoryError:
        raise StoredFileError(f"{path}: is a folder; expected a stored JSON file") from None
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: stored file not found; restore it (git checkout) or run the command that "
                                "writes it") from None


NUMBERS_KEY = "tdcr_lite numbers"  # the PNG text field naming the numbers file a figure was drawn from


def numbers_stamp(numbers_file) -> str:
    """'<file name> sha256 <digest>' of the numbers file a figure illustrates."""
    path = Path(numbers_file)
    return f"{path.name} sha256 {hashlib.sha256(path.read_bytes()).hexdigest()}"


def stored_stamp(path) -> str | None:
    """The numbers stamp a PNG was saved with (None: no PNG there, not readable, or saved without one)."""
    try:
        from PIL import Image  # matplotlib's own dependency

        with Image.open(path) as image:
            return image.text.get(NUMBERS_KEY)
    except (OSError, ValueError, AttributeError):
        return None


def save_figure(fig, path, dpi: int = 110, numbers=None) -> bool:
    """Save a figure atomically. With numbers (the JSON file, already written, that holds what the figure shows),
    a PNG is written only when that file's bytes differ from the ones it was last drawn from (its SHA-256 is in
    the PNG's text field NUMBERS_KEY), or when the PNG is missing. Why: rendering is not bit-stable (a path
    snapped to the pixel grid moves by a pixel for a 1e-12 change, and the same data drawn after other figures
    can land differently), while the numbers files are stored at STORED_DIGITS and repeat byte for byte; so the
    PNGs repeat with them. Delete a PNG to redraw it after a change of style alone. Returns True if written."""
    path = Path(path)
    suffix = path.suffix.lstrip(".") or "png"
    metadata = None
    if numbers is not None:
        stamp = numbers_stamp(numbers)
        if path.is_file() and stored_stamp(path) == stamp:
            return False
        metadata = {NUMBERS_KEY: stamp}
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=suffix, dpi=dpi, metadata=metadata)
    return True
