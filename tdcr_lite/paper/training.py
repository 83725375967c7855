"""Training the shipped policies (and any set of policies) through the shipped surrogate, and reading their records.

A set of policies is {name: (checkpoint, PolicyConfig, PolicyTrainConfig)}, the shape of `config.SHIPPED`;
checkpoint paths relative to the repository are resolved against it (`config.path`).
"""
from __future__ import annotations

from dataclasses import replace

from .. import data, surrogate
from ..train_policy import load_controller, load_policy, train
from . import config


def shipped_surrogate():
    """The shipped GRU surrogate (eval mode): the model every policy here trains through and deploys with."""
    return surrogate.load(config.path(config.SURROGATE))[0]


def shipped_controller(name: str, model=None):
    """A shipped policy deployed on the robot with the shipped surrogate as its state estimator."""
    return load_controller(config.path(config.SHIPPED[name][0]), model or shipped_surrogate())


def train_configs(configs: dict, data_path=None, progress: bool = True, log=print) -> dict:
    """Train (or resume) each {name: (checkpoint, PolicyConfig, PolicyTrainConfig)} through the shipped surrogate,
    its state size taken from the surrogate; {name: training history}. data_path: default the shipped dataset."""
    dataset, model = data.load(data_path or config.path(config.DATASET)), shipped_surrogate()
    histories = {}
    for name, (path, pcfg, tcfg) in configs.items():
        _, histories[name] = train(dataset, model, replace(pcfg, state_dim=model.config.hidden), tcfg,
                                   config.path(path), progress=progress, log=log)
    return histories


def train_shipped(data_path=None, names=None, iterations: int | None = None, progress: bool = True,
                  log=print, action_weight: float | None = None, out=None, horizon_steps: int | None = None,
                  motion_weight: float | None = None) -> dict:
    """Train (or resume) the shipped policies through the shipped surrogate; {name: training record}.
    iterations / action_weight / horizon_steps / motion_weight override the shipped configuration, out the
    checkpoint path (one name)."""
    overrides = {k: v for k, v in (("iterations", iterations), ("action_weight", action_weight),
                                   ("horizon_steps", horizon_steps), ("motion_weight", motion_weight)) if v is not None}
    shipped = config.SHIPPED
    configs = {name: (out or shipped[name][0], shipped[name][1], replace(shipped[name][2], **overrides))
               for name in names or shipped}
    train_configs(configs, data_path, progress, log)
    records = {}
    for name, (path, _, _) in configs.items():
        records[name] = training_record(path)
        log(f"trained {path}: {records[name]['iterations']} iterations in {records[name]['seconds']:.0f} s")
    return records


def training_record(path) -> dict:
    """Iterations, training seconds and best iteration of a policy checkpoint, from its metadata."""
    _, payload = load_policy(config.path(path))
    meta = payload["meta"]
    return {"path": str(path), "iterations": meta.get("iterations_total"), "seconds": meta.get("training_seconds"),
            "best_iteration": meta.get("iteration"), "val_objective": meta.get("val_objective")}
