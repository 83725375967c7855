"""Training the shipped policies (and any set of policies) through the shipped surrogate, and reading their records.

A set of policies is {name: (checkpoint, PolicyConfig, PolicyTrainConfig[, surrogate kind])}, as `entry` gives a
shipped one; checkpoint paths relative to the repository are resolved against it (`artefacts.path`).
"""
from __future__ import annotations

import logging
from dataclasses import asdict, replace

from .. import data, surrogate
from ..config_options import applied
from ..deployment import load_controller
from ..policy import load_policy
from ..train_policy import train
from . import artefacts, config

logger = logging.getLogger(__name__)


SEED_FIELD = "{seed}"  # where the training seed goes in a checkpoint name of a seed stack
SURROGATES = {"gru": artefacts.SURROGATE, "mlp": artefacts.MLP}  # the surrogate a policy trains through, by kind


def shipped_surrogate(kind: str = "gru"):
    """The shipped surrogate (eval mode): the GRU every Table I policy trains through and deploys with, or the
    memoryless MLP (kind="mlp") of one ablation row."""
    return surrogate.load(artefacts.path(SURROGATES[kind]))[0]


def entry(name: str) -> tuple:
    """(checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind) of a shipped or an ablation policy."""
    spec = config.SHIPPED.get(name) or config.ABLATION.get(name)
    if spec is not None:
        return artefacts.CHECKPOINTS[name], spec.policy, spec.train, spec.surrogate
    raise KeyError(f"unknown policy {name!r}; expected one of {sorted(config.SHIPPED) + sorted(config.ABLATION)}")


def trained_surrogate_path(policy_path) -> str | None:
    """The surrogate (relative to the repository) that a shipped or ablation policy, named by its checkpoint path,
    was trained through; None for any other file. Its checkpoint may predate the record a training now keeps
    (`deployment.trained_surrogate`), so the configuration says which."""
    from pathlib import Path

    target = Path(policy_path).absolute().resolve()
    for name in (*config.SHIPPED, *config.ABLATION):
        path, _, _, kind = entry(name)
        if artefacts.path(path).resolve() == target:
            return SURROGATES[kind]
    return None


def shipped_controller(name: str, model=None):
    """A shipped (or ablation) policy deployed on the robot with the surrogate it was trained through as its state
    estimator (model: that surrogate, if already loaded)."""
    path, _, _, kind = entry(name)
    return load_controller(artefacts.path(path), model if model is not None and kind == "gru" else shipped_surrogate(kind))


def prepared(configs: dict, data_path=None, surrogates: dict | None = None) -> tuple:
    """(the dataset, {name: (checkpoint path, PolicyConfig, PolicyTrainConfig, surrogate kind, surrogate)}) of
    {name: (checkpoint, PolicyConfig, PolicyTrainConfig[, surrogate kind])}: each surrogate loaded once, of that
    kind (default the GRU). data_path: default the shipped dataset. surrogates: {kind: checkpoint} to train through
    instead of the shipped ones (`SURROGATES`). ValueError, before anything trains, where a policy that reads the
    surrogate state h_t expects another state size than its surrogate's hidden width."""
    dataset = data.load(data_path or artefacts.path(artefacts.DATASET), min_sessions=data.MIN_TRAINING_SESSIONS)
    paths = {**SURROGATES, **(surrogates or {})}
    models, out = {}, {}
    for name, (path, pcfg, tcfg, *kind) in configs.items():
        kind = kind[0] if kind else "gru"
        if kind not in models:
            models[kind] = surrogate.load(artefacts.path(paths[kind]))[0]
        hidden = models[kind].config.hidden
        if pcfg.use_state and pcfg.state_dim != hidden:  # checked, never patched: the configuration is the record
            raise ValueError(f"{name}: PolicyConfig.state_dim is {pcfg.state_dim}, but its surrogate "
                             f"{paths[kind]} has a hidden width of {hidden}; set state_dim={hidden}")
        out[name] = (artefacts.path(path), pcfg, tcfg, kind, models[kind])
    return dataset, out


def train_configs(configs: dict, data_path=None, progress: bool = True, resume: bool = True,
                  surrogates: dict | None = None) -> dict:
    """Train (or resume) each {name: (checkpoint, PolicyConfig, PolicyTrainConfig[, surrogate kind])}, one after
    another, through its surrogate (`prepared`); {name: training history}. resume=False starts each afresh."""
    dataset, entries = prepared(configs, data_path, surrogates)
    return {name: train(dataset, model, pcfg, tcfg, path, resume=resume, progress=progress)[1]
            for name, (path, pcfg, tcfg, _, model) in entries.items()}


def train_shipped(data_path=None, names=None, changes: dict | None = None, out=None, progress: bool = True,
                  resume: bool = True, seeds=None) -> dict:
    """Train (or resume) the shipped policies (or the named shipped and ablation ones) through their surrogate;
    {name: training record}.
    changes: {PolicyTrainConfig field, dotted for a nested one ("augmentation.bias_mm"): value} in place of the
    shipped configuration's (`config_options.applied`); out: the checkpoint path (one name). seeds: train one policy
    per training seed, one after another, at `out` with "{seed}" replaced by the seed (one name); the records are
    then keyed "<name> seed <seed>"."""
    names = list(names or config.SHIPPED)
    if seeds is not None and (len(names) != 1 or out is None or SEED_FIELD not in str(out)):
        raise ValueError(f"seeds: train one name, to checkpoints named by --out with {SEED_FIELD} in it (for "
                         f"example build/seeds/augmented_seed{SEED_FIELD}.pt); got names {names}, out {out}")
    if seeds is not None and len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: each training seed once, got {list(seeds)}")
    configs = {}
    for name in names:
        path, pcfg, tcfg, kind = entry(name)
        if seeds is None:
            configs[name] = (out or path, pcfg, applied(tcfg, changes or {}), kind)
        for seed in seeds or ():
            configs[f"{name} seed {seed}"] = (str(out).replace(SEED_FIELD, str(seed)), pcfg,
                                              applied(replace(tcfg, seed=int(seed)), changes or {}), kind)
    train_configs(configs, data_path, progress, resume=resume)
    records = {}
    for name, (path, *_) in configs.items():
        records[name] = training_record(path)
        logger.info(f"trained {path}: {records[name]['iterations']} iterations in {records[name]['seconds']:.0f} s")
    return records


def trained(path, tcfg, pcfg=None) -> bool:
    """Whether this configuration's training has ended at path: the checkpoint was trained with tcfg (and pcfg, when
    given) and records all of tcfg's iterations. While it trains, the file already holds the best iteration so far,
    without them (`train_policy`), so a file that exists is not yet a trained policy; and a shipped name whose
    configuration `config` has changed holds a policy of the old one, which must be trained again."""
    path = artefacts.path(path)
    if not path.exists():
        return False
    meta = load_policy(path)[1]["meta"]
    configs = meta.get("configs") or {}
    return (meta.get("iterations_total") == tcfg.iterations and configs.get("train") == asdict(tcfg)
            and (pcfg is None or configs.get("policy") == asdict(pcfg)))


def training_record(path) -> dict:
    """Iterations, training seconds and best iteration of a policy checkpoint, from its metadata."""
    _, payload = load_policy(artefacts.path(path))
    meta = payload["meta"]
    return {"path": str(path), "iterations": meta.get("iterations_total"), "seconds": meta.get("training_seconds"),
            "best_iteration": meta.get("iteration"), "val_objective": meta.get("val_objective")}
