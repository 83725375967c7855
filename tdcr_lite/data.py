"""The dataset: file format, validated loading, splits by whole session, normalisation from the training split.

File format (version 2): one NumPy `.npz` archive, loadable without pickle, holding

| array       | shape    | dtype   | content                                                                 |
| ----------- | -------- | ------- | ----------------------------------------------------------------------- |
| `obs`       | (N, 24)  | float32 | o_t = motor lengths l (9, mm), motor velocities v (9, mm/s), tip position (3, mm), tip rotation vector (3, rad), as measured |
| `action`    | (N, 9)   | float32 | commanded motor velocities a_t (mm/s) applied after observing o_t      |
| `reference` | (N, 6)   | float32 | the commanded reference pose T*_t the collecting controller steered o_{t+1} towards (mm, rad) |
| `true_pose` | (N, 6)   | float32 | noise-free, latency-free tip pose at the time of o_t (mm, rad); teaching and evaluation only |
| `session`   | (N,)     | int32   | session id; each session's rows are contiguous and in time order        |
| `step`      | (N,)     | int32   | step index within the session (0, 1, 2, ...), 50 Hz                     |
| `meta`      | ()       | unicode | JSON: format name and version, rate, units, channel names, seed, the    |
|             |          |         | collection config, the robot parameters, each session's drawn physics, |
|             |          |         | and a SHA-256 checksum of every array                                   |

Within a session, o_{t+1} is the result of applying a_t to the robot in the state observed as o_t. Version 1 (no
`reference`: data not collected by tracking) is refused with a message saying how to regenerate the file.
"""
from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .atomic import atomic_write
from .kinematics import N_TENDONS
from .robot import OBS_DIM, OBS_NAMES

FORMAT_NAME = "tdcr_lite.dataset"
FORMAT_VERSION = 2
ARRAY_SPECS = {  # name: (trailing shape, dtype)
    "obs": ((OBS_DIM,), np.float32),
    "action": ((N_TENDONS,), np.float32),
    "reference": ((6,), np.float32),
    "true_pose": ((6,), np.float32),
    "session": ((), np.int32),
    "step": ((), np.int32),
}
UNITS = {
    "obs": "l: mm, v: mm/s, position: mm, rotation vector: rad",
    "action": "mm/s (commanded motor velocities)",
    "reference": "position mm, rotation vector rad (commanded reference pose)",
    "true_pose": "position mm, rotation vector rad",
    "time": "step index at 50 Hz (dt = 0.02 s)",
}


class DatasetError(ValueError):
    """A dataset file is missing, unreadable, of another version, or fails validation."""


@dataclass
class Dataset:
    obs: np.ndarray  # (N, 24) float32
    action: np.ndarray  # (N, 9) float32, mm/s
    reference: np.ndarray  # (N, 6) float32, mm and rad: the commanded reference pose T*_t (target of o_{t+1})
    true_pose: np.ndarray  # (N, 6) float32, mm and rad
    session: np.ndarray  # (N,) int32
    step: np.ndarray  # (N,) int32
    meta: dict

    @property
    def session_ids(self) -> list[int]:
        """Session ids in file order."""
        ids, first = np.unique(self.session, return_index=True)
        return [int(i) for i in ids[np.argsort(first)]]

    def rows(self, session_id: int) -> slice:
        """The contiguous rows of one session."""
        idx = np.flatnonzero(self.session == session_id)
        if idx.size == 0:
            raise KeyError(f"session {session_id} is not in the dataset (sessions: {self.session_ids})")
        return slice(int(idx[0]), int(idx[-1]) + 1)

    def select(self, session_ids) -> "Dataset":
        """A dataset with only the given sessions (in the given order)."""
        parts = [self.rows(int(s)) for s in session_ids]
        take = lambda a: np.concatenate([a[p] for p in parts])  # noqa: E731
        return Dataset(**{name: take(getattr(self, name)) for name in ARRAY_SPECS}, meta=dict(self.meta))

    @property
    def dt_s(self) -> float:
        return float(self.meta["dt_s"])

    def arrays(self) -> dict:
        return {name: getattr(self, name) for name in ARRAY_SPECS}

    def fingerprint(self) -> str:
        """SHA-256 over every array (dtype, shape, bytes): what a resumed training run checks it trains on."""
        h = hashlib.sha256()
        for name, a in self.arrays().items():
            h.update(f"{name}|{_checksum(a)}|".encode())
        return h.hexdigest()


def _checksum(a: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def from_collection(collected: dict, command: str = "") -> Dataset:
    """Wrap the output of `collect.collect` as a Dataset with complete metadata."""
    arrays = collected["arrays"]
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "tdcr_lite_version": __version__,
        "command": command,
        "rate_hz": 1.0 / collected["meta"]["dt_s"],
        "units": UNITS,
        "obs_names": OBS_NAMES,
        "action_names": [f"a{j}_mm_s" for j in range(N_TENDONS)],
        "seed": collected["meta"]["collection"]["seed"],
        **collected["meta"],
    }
    return Dataset(**{k: arrays[k] for k in ARRAY_SPECS}, meta=meta)


def save(dataset: Dataset, path) -> Path:
    """Write the dataset atomically (temporary file in the same folder, then rename). Returns the path."""
    path = Path(path)
    _validate_arrays(dataset.arrays(), path)
    meta = dict(dataset.meta)
    meta["format"], meta["format_version"] = FORMAT_NAME, FORMAT_VERSION
    meta["shapes"] = {k: list(v.shape) for k, v in dataset.arrays().items()}
    meta["sha256"] = {k: _checksum(v) for k, v in dataset.arrays().items()}
    with atomic_write(path, "wb") as f:
        np.savez_compressed(f, meta=np.array(json.dumps(meta, sort_keys=True)), **dataset.arrays())
    return path


MAX_UNCOMPRESSED_BYTES = 2**30  # a dataset's arrays, uncompressed: the shipped one holds 11 MB, `make-data`'s
#   largest (200 sessions x 300 s) 0.55 GB; checked from the archive's directory before anything is decompressed


def _check_archive(path: Path) -> None:
    """The file is a zip archive (what .npz is) whose members decompress to at most MAX_UNCOMPRESSED_BYTES."""
    if not zipfile.is_zipfile(path):
        raise DatasetError(f"{path}: unreadable dataset archive (no zip directory: truncated, or not an .npz)")
    try:
        with zipfile.ZipFile(path) as z:
            size = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable dataset archive (truncated or corrupt): {exc}") from exc
    if size > MAX_UNCOMPRESSED_BYTES:
        raise DatasetError(f"{path}: its arrays decompress to {size / 2**30:.1f} GB; at most "
                           f"{MAX_UNCOMPRESSED_BYTES / 2**30:g} GB are read")


MIN_TRAINING_SESSIONS = 3  # a training needs a session each for its training, validation and test splits


def load(path, min_sessions: int = 1) -> Dataset:
    """Load and validate a dataset file (with at least min_sessions sessions: MIN_TRAINING_SESSIONS to train on
    it); raises DatasetError naming the file and what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: dataset file not found")
    if not os.access(path, os.R_OK):
        raise DatasetError(f"{path}: not readable by this user (its permissions); expected a dataset you may read")
    _check_archive(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            if "meta" not in names:
                raise DatasetError(f"{path}: no 'meta' entry; not a tdcr_lite dataset")
            meta = json.loads(str(z["meta"][()]))
            if not isinstance(meta, dict):
                raise DatasetError(f"{path}: meta is a JSON {type(meta).__name__}; expected an object")
            _check_format(meta, path)
            missing = [k for k in ARRAY_SPECS if k not in names]
            if missing:
                raise DatasetError(f"{path}: missing array(s) {missing}")
            arrays = {k: z[k] for k in ARRAY_SPECS}
    except DatasetError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise DatasetError(f"{path}: unreadable dataset archive (truncated or corrupt): {exc}") from exc
    sums = meta.get("sha256", {})
    for k, a in arrays.items():
        if sums.get(k) != _checksum(a):
            raise DatasetError(f"{path}: array '{k}' does not match its SHA-256 checksum (file modified or corrupt)")
    _validate_arrays(arrays, path)
    dataset = Dataset(**arrays, meta=meta)
    if len(dataset.session_ids) < min_sessions:
        raise DatasetError(f"{path}: {len(dataset.session_ids)} session(s); training needs at least {min_sessions} "
                           "(one each for the training, validation and test splits)")
    return dataset


def _check_format(meta: dict, path) -> None:
    """The file's format name and version, checked before its arrays are."""
    if meta.get("format") != FORMAT_NAME:
        raise DatasetError(f"{path}: meta.format is {meta.get('format')!r}, expected {FORMAT_NAME!r}")
    if meta.get("format_version") == 1:
        raise DatasetError(f"{path}: format version 1 has no commanded references (data not collected by tracking); "
                           "regenerate it with `tdcr-lite make-data`")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{path}: meta.format_version is {meta.get('format_version')!r}; this tdcr_lite reads "
                           f"version {FORMAT_VERSION}")


def _validate_arrays(arrays: dict, path) -> None:
    n = arrays["obs"].shape[0] if arrays["obs"].ndim else -1
    for k, (trailing, dtype) in ARRAY_SPECS.items():
        a = arrays[k]
        if a.dtype != dtype or a.shape != (n, *trailing):
            raise DatasetError(f"{path}: array '{k}' has shape {a.shape} dtype {a.dtype}, expected {(n, *trailing)} {np.dtype(dtype)}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise DatasetError(f"{path}: array '{k}' contains NaN or inf")
    session, step = arrays["session"], arrays["step"]
    if n == 0:
        raise DatasetError(f"{path}: the dataset is empty")
    starts = np.flatnonzero(np.diff(session, prepend=session[0] - 1) != 0)
    if len(np.unique(session)) != len(starts):
        raise DatasetError(f"{path}: the rows of each session must be contiguous")
    expected_step = np.arange(n) - np.repeat(starts, np.diff(np.append(starts, n)))
    if not np.array_equal(step, expected_step):
        raise DatasetError(f"{path}: 'step' must count 0, 1, 2, ... within each session")


def split_sessions(session_ids, val_fraction: float = 0.15, test_fraction: float = 0.15, seed: int = 0) -> dict:
    """Split whole sessions into {'train', 'val', 'test'} lists of ids, by a seeded permutation.

    Each non-empty fraction gets at least one session; train keeps at least one.
    """
    ids = sorted(int(s) for s in session_ids)
    if not (0 <= val_fraction < 1 and 0 <= test_fraction < 1 and val_fraction + test_fraction < 1):
        raise ValueError("split_sessions: fractions must be in [0, 1) and sum below 1")
    n = len(ids)
    n_val = max(1, round(val_fraction * n)) if val_fraction > 0 else 0
    n_test = max(1, round(test_fraction * n)) if test_fraction > 0 else 0
    if n - n_val - n_test < 1:
        raise ValueError(f"split_sessions: {n} session(s) cannot make train/val/test splits of {1}/{n_val}/{n_test}")
    order = np.random.default_rng(seed).permutation(n)
    chosen = [ids[i] for i in order]
    return {
        "train": sorted(chosen[n_val + n_test:]),
        "val": sorted(chosen[:n_val]),
        "test": sorted(chosen[n_val:n_val + n_test]),
    }


@dataclass
class Normalization:
    """Per-channel mean and std of observations, actions and one-step observation changes (training split only).

    Stored inside every model that uses it, so a model never depends on the dataset it was trained on.
    """

    obs_mean: np.ndarray  # (24,)
    obs_std: np.ndarray  # (24,)
    action_mean: np.ndarray  # (9,)
    action_std: np.ndarray  # (9,)
    delta_mean: np.ndarray  # (24,) mean of o_{t+1} - o_t within sessions
    delta_std: np.ndarray  # (24,)
    sessions: list  # the sessions the statistics came from

    def to_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}

    @staticmethod
    def from_dict(d: dict) -> "Normalization":
        return Normalization(**{k: (np.asarray(v, dtype=np.float64) if k != "sessions" else list(v)) for k, v in d.items()})


STD_FLOOR = 1e-6  # a channel that never varies is scaled by 1, not by 1/0


def normalization(dataset: Dataset, train_sessions) -> Normalization:
    """Statistics from the given (training) sessions only."""
    train = dataset.select(train_sessions)
    obs, act = train.obs.astype(np.float64), train.action.astype(np.float64)
    same = train.session[1:] == train.session[:-1]
    delta = (obs[1:] - obs[:-1])[same]
    std = lambda x: np.maximum(x.std(0), STD_FLOOR)  # noqa: E731
    return Normalization(obs.mean(0), std(obs), act.mean(0), std(act), delta.mean(0), std(delta),
                         sorted(int(s) for s in train_sessions))


def window_starts(dataset: Dataset, session_ids, length: int) -> np.ndarray:
    """Rows r such that rows r .. r + length - 1 all lie in one of the given sessions (int64, sorted)."""
    starts = []
    for sid in session_ids:
        rows = dataset.rows(int(sid))
        last = rows.stop - length
        if last >= rows.start:
            starts.append(np.arange(rows.start, last + 1))
    if not starts:
        raise ValueError(f"window_starts: no session in {list(session_ids)} is at least {length} steps long")
    return np.concatenate(starts).astype(np.int64)
