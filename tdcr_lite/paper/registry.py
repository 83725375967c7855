"""Every policy checkpoint named by what it is.

A trained policy is fixed by three things: its policy configuration, its training configuration (the training seed
included) and the surrogate it trains through. `key` hashes the three; `checkpoint` maps them to one path:

- the shipped name, where `config.SHIPPED` or `config.ABLATION` declares this configuration (the aliases: Table I's
  rows and the ablation keep names a reader can find);
- else `<folder>/policy_<key>.pt` for the first tracked folder that holds it: `artefacts.POLICY_DIR` (the sweep
  policies), then any folder the caller adds (`tracked`: the studies add theirs);
- else `<directory>/policy_<key>.pt` (default `artefacts.POLICY_DIR`; the tuning trains into `artefacts.TUNING_DIR`, a
  research script into its own folder).

So the same configuration, asked for by the tuning, a sweep, the seed study or a research script, is one file,
trained once, and nothing needs to know that "this candidate is the shipped run".

The surrogate is named by a label: "gru" and "mlp" are the shipped two (`training.SURROGATES`); a study that trains
through another surrogate passes a label of its own that names it (for example that file's weight digest,
`checkpoint.state_digest`).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

from . import artefacts, config

KEY_LENGTH = 16  # hex digits of the SHA-256 kept in a file name (64 bits: no collision among any study's policies)
PREFIX = "policy_"


def key(pcfg, tcfg, surrogate: str = "gru") -> str:
    """The content key of a policy: SHA-256 over the canonical JSON of its policy configuration, its training
    configuration and its surrogate's label, the first KEY_LENGTH hex digits. Floats are written by repr, so the
    key is the same on every machine."""
    if not isinstance(surrogate, str) or not surrogate:
        raise ValueError(f"registry.key: surrogate is a label (str, e.g. 'gru'), got {surrogate!r}")
    text = json.dumps({"policy": asdict(pcfg), "training": asdict(tcfg), "surrogate": surrogate}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def aliases() -> dict:
    """{key: shipped checkpoint path} of every policy `config.SHIPPED` and `config.ABLATION` name. Two names of one
    configuration would make the map ambiguous: refused."""
    out = {}
    named = [(name, artefacts.CHECKPOINTS[name], spec.policy, spec.train, spec.surrogate)
             for name, spec in {**config.SHIPPED, **config.ABLATION}.items()]
    for name, path, pcfg, tcfg, surrogate in named:
        k = key(pcfg, tcfg, surrogate)
        if k in out:
            raise ValueError(f"config: {name!r} ({path}) is the same configuration as {out[k]}")
        out[k] = str(path)
    return out


def checkpoint(pcfg, tcfg, surrogate: str = "gru", directory=None, tracked: tuple = ()) -> str:
    """The checkpoint of this policy (a path relative to the repository where it is one of the package's, as
    `artefacts.path` resolves): its shipped name, else its file in the first of artefacts.POLICY_DIR and `tracked`
    (folders relative to the repository) that holds it, else its file in `directory` (default artefacts.POLICY_DIR)."""
    k = key(pcfg, tcfg, surrogate)
    shipped = aliases().get(k)
    if shipped is not None:
        return shipped
    name = f"{PREFIX}{k}.pt"
    for folder in (artefacts.POLICY_DIR, *tracked):
        if artefacts.path(f"{folder}/{name}").exists():
            return f"{folder}/{name}"
    return f"{artefacts.POLICY_DIR}/{name}" if directory is None else str(Path(directory) / name)


def entry(pcfg, tcfg, surrogate: str = "gru", directory=None, tracked: tuple = ()) -> tuple:
    """(checkpoint, PolicyConfig, PolicyTrainConfig, surrogate) as `training.train_configs` takes it."""
    return checkpoint(pcfg, tcfg, surrogate, directory, tracked), pcfg, tcfg, surrogate
