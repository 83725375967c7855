"""Where a command may write: one rule that keeps the repository's shipped files as shipped.

A shipped file is a file that exists in the repository's `data_sample/`, `figures/` or `studies/checkpoints/`. A command replaces one only
when it regenerates it: the file is the command's own output and no option changes what the file would hold. The
user can still replace it on purpose with `--replace-shipped`. A file of another kind (a dataset over a
checkpoint, a policy over a surrogate) is never replaced, whoever asks.
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

SHIPPED_FOLDERS = ("data_sample", "figures", "studies/checkpoints")  # relative to the repository
SUFFIX = {"dataset": ".npz", "surrogate": ".pt", "policy": ".pt", "tip path": ".npy"}  # what each kind is saved as
_CHECKPOINT_KINDS = {"tdcr_lite.surrogate": "surrogate", "tdcr_lite.policy": "policy"}


class OutputRefused(ValueError):
    """A write that would give a file the wrong suffix, replace a file of another kind, or replace a shipped file."""


def file_kind(path) -> str | None:
    """What the file at path holds: 'dataset', 'surrogate', 'policy', 'tip path', 'a file tdcr_lite does not
    read' (anything else, unreadable files included), or None when nothing is there."""
    path = Path(path)
    if not path.exists():
        return None
    other = "a file tdcr_lite does not read"
    if not path.is_file():
        return other
    try:
        if path.suffix == ".npz":
            import numpy as np

            with np.load(path, allow_pickle=False) as archive:
                meta = json.loads(str(archive["meta"]))
            return "dataset" if isinstance(meta, dict) and meta.get("format") == "tdcr_lite.dataset" else other
        if path.suffix == ".pt":
            import torch

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                payload = torch.load(path, map_location="cpu", weights_only=True)
            return _CHECKPOINT_KINDS.get(payload.get("format"), other) if isinstance(payload, dict) else other
        if path.suffix == ".npy":
            return "tip path"
    except Exception:  # numpy, torch and json raise many kinds for a damaged file: it is not one of ours
        return other
    return other


def shipped(path, repo) -> bool:
    """Whether path is a file the repository at `repo` ships: an existing file in one of SHIPPED_FOLDERS."""
    path = Path(path).absolute()
    if not path.is_file():
        return False
    return any(path.resolve().is_relative_to((Path(repo) / folder).resolve()) for folder in SHIPPED_FOLDERS)


def check_output(path, kind: str, repo, *, regenerates=None, changes=(), replace: bool | None = None,
                 flag: str = "--out") -> None:
    """Refuse (OutputRefused, one sentence naming the file and the flag) a write of a `kind` file to path that
    would give it a suffix other than SUFFIX[kind], replace a file of another kind, or replace a shipped file.

    A shipped file may be replaced when path is `regenerates` (the command's own shipped output) and `changes` (the
    options given that change what the file would hold, as the user typed them) is empty, or when `replace` is True
    (the user passed --replace-shipped; None: the command has no such flag)."""
    path = Path(path).absolute()
    shown = _shown(path, repo)
    if path.suffix != SUFFIX[kind]:
        raise OutputRefused(f"{flag} {shown}: a {kind} is saved as a {SUFFIX[kind]} file")
    found = file_kind(path)
    if found is not None and found != kind:
        holds = found if found.startswith("a file") else f"a {found}"
        raise OutputRefused(f"{flag} {shown}: holds {holds}, and this command writes a {kind}; choose another file")
    if not shipped(path, repo) or replace:
        return
    own = regenerates is not None and path.resolve() == Path(regenerates).absolute().resolve()
    if own and not changes:
        return
    choose = f"write elsewhere with {flag} FILE{SUFFIX[kind]}" + (", or pass --replace-shipped to replace it"
                                                                 if replace is not None else "")
    if own:
        verb = "changes" if len(changes) == 1 else "change"
        raise OutputRefused(f"{shown}: a shipped file, and {', '.join(changes)} {verb} what it would hold: {choose}")
    raise OutputRefused(f"{shown}: a shipped file this command does not regenerate: {choose}")


def _shown(path: Path, repo) -> str:
    """path relative to the repository when inside it."""
    try:
        return str(path.resolve().relative_to(Path(repo).resolve()))
    except ValueError:
        return str(path)
