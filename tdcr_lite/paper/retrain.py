"""The full retrain as a task graph, run on Dask distributed: the data, then the surrogates, then the policies (one
task per policy, or per group a caller forms: the studies' seed stacks), then the main job's evaluation.

    graph = retrain_graph()                       # {key: Task}, the shipped models and the main job
    run(graph)                                    # here, one task after another in dependency order
    with local_client() as client:                # a local cluster: one worker per core, one torch thread each
        run(graph, client)
    run(graph, Client("tcp://host:8786"))         # a cluster started by the user's own tools (dask-jobqueue, ...)

Every task is resumable and idempotent: training resumes from its `<out>.last.pt` state, and a finished training
state is not trained again, so a task whose worker died reruns where it stopped, and a rerun of the whole graph
only finishes what is missing. Every task loads its inputs from files (the dataset, the surrogate checkpoints), so
the graph runs the same on one machine or many that share the checkout's folder. Dask distributed is an optional
dependency (`pip install -e .[cluster]`); `run` without a client needs nothing beyond the package.
"""
from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from . import artefacts, config

logger = logging.getLogger(__name__)

POLICY_PREFIX = "policy-"


@dataclass(frozen=True)
class Task:
    """fn(*args, *results of `after`, **kwargs): one unit of work and the keys it waits for."""

    fn: object
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)
    after: tuple = ()


# ------------------------------------------------------------------ the tasks (top-level: a worker imports them)
def ensure_dataset(data_path, collection=config.COLLECTION, command: str = "tdcr-lite reproduce --retrain") -> str:
    """The dataset at data_path, collected with `collection` if the file is missing (its meta records `command`);
    its path."""
    from .dataset_check import make_dataset

    if not Path(data_path).exists():
        make_dataset(collection, data_path, command=command)
    return str(data_path)


def train_surrogate(data_path, kind: str, out, model_config, train_config, *_after) -> dict:
    """Train (or resume, or find finished) one surrogate; {"surrogates": {kind: training record}}."""
    from .. import data
    from ..train_surrogate import train

    _, history = train(data.load(data_path), model_config, train_config, out, progress=False)
    return {"surrogates": {kind: {"path": str(out), "seconds": history["seconds"],
                                  "iterations": len(history["train_loss"]),
                                  "best_iteration": history.get("best_iteration")}}}


def train_policies(data_path, configs: dict, surrogates: dict, *_after) -> dict:
    """Train (or resume, or find finished) the policies of one task, one after another; {"policies": {name:
    training record}}."""
    from .training import train_configs

    train_configs(configs, data_path, progress=False, surrogates=surrogates)
    return records(configs)


def records(configs: dict) -> dict:
    """{"policies": {name: training record}} of trained {name: (checkpoint, ...)}: what a policy task returns."""
    from .training import training_record

    return {"policies": {name: training_record(path) for name, (path, *_) in configs.items()}}


def evaluate(data_path, out_dir, *trained, processes: int = 2) -> dict:
    """The main job's evaluation of what the graph trained (`reproduce.reproduce`, the training records into its
    run record); in `processes` processes, one in a daemonic worker, which may not start one. Returns what the
    main job returns, without Table I's per-run arrays."""
    from .reproduce import reproduce

    training = {"surrogates": {}, "policies": {}}
    for record in trained:
        for what, records in record.items():
            training[what].update(records)
    processes = 1 if multiprocessing.current_process().daemon else processes
    results = reproduce(data_path, out_dir, processes=processes, training=training)
    results["table1"] = {k: v for k, v in results["table1"].items() if k != "evaluated"}
    return results


# ------------------------------------------------------------------ the graph
def all_policies() -> dict:
    """{name: (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every shipped model the main job
    evaluates: Table I's policies, the ablation's and the sweep policies (Fig. 4, 5)."""
    from . import sweeps
    from .training import entry

    out = {name: entry(name) for name in (*config.SHIPPED, *config.ABLATION)}
    shipped = {str(path) for path, *_ in out.values()}
    out.update({f"sweep_{name}": (path, p, t, "gru") for name, (path, p, t) in sweeps.sweep_configs().items()
                if str(path) not in shipped})  # a sweep point that is a shipped policy is trained once
    return out


SHIPPED_SURROGATES = {"gru": (artefacts.SURROGATE, config.GRU), "mlp": (artefacts.MLP, config.MLP_BASELINE)}


def training_graph(data_path=None, policies: dict | None = None, surrogates: dict | None = None,
                   surrogate_train=config.SURROGATE_TRAIN, collection=config.COLLECTION,
                   trained_surrogates: dict | None = None, group=None, trainer=train_policies) -> dict:
    """The data, the surrogates {kind: (checkpoint, SurrogateConfig)} (default the shipped two) and the policies
    {name: (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} (default `all_policies`), each policy
    training after its surrogate. trained_surrogates {kind: checkpoint}: surrogates to train through as they are,
    without a task (surrogates then defaults to none). Paths relative to the repository are resolved against it.

    One task per policy, unless group(name, PolicyConfig, PolicyTrainConfig, kind) gives several the same key:
    those are one task, trainer(data_path, {name: entry}, {kind: surrogate checkpoint}) (a top-level function, so
    a worker imports it; default `train_policies`, one after another)."""
    data_path = str(artefacts.path(data_path or artefacts.DATASET))
    trained = dict(trained_surrogates or {})
    surrogates = (SHIPPED_SURROGATES if not trained else {}) if surrogates is None else surrogates
    policies = all_policies() if policies is None else policies
    graph = {"data": Task(ensure_dataset, (data_path, collection))}
    for kind, (path, model_config) in surrogates.items():
        graph[f"surrogate-{kind}"] = Task(train_surrogate, (data_path, kind, str(artefacts.path(path)), model_config,
                                                            surrogate_train), after=("data",))
    checkpoints = {kind: str(artefacts.path(path)) for kind, (path, _) in surrogates.items()}
    checkpoints.update({kind: str(artefacts.path(path)) for kind, path in trained.items()})
    groups = {}
    for name, (path, pcfg, tcfg, kind) in policies.items():
        if kind not in checkpoints:
            raise ValueError(f"policies[{name!r}]: trains through surrogate kind {kind!r}; the graph has "
                             f"{sorted(checkpoints)}")
        key = name if group is None else group(name, pcfg, tcfg, kind)
        groups.setdefault(key, {})[name] = (path, pcfg, tcfg, kind)
    for members in groups.values():
        kind = next(iter(members.values()))[3]
        graph[POLICY_PREFIX + "+".join(members)] = Task(trainer, (data_path, members, checkpoints),
                                                        after=(f"surrogate-{kind}",) if kind in surrogates else ("data",))
    return graph


def retrain_graph(data_path=None, out_dir=None, processes: int = 2) -> dict:
    """`training_graph` of the shipped models, then the main job's evaluation of them into out_dir (`evaluate`, in
    `processes` processes)."""
    graph = training_graph(data_path)
    trained = tuple(k for k in graph if k.startswith(("surrogate-", POLICY_PREFIX)))
    out_dir = str(artefacts.path(out_dir or artefacts.FIGURES))
    graph["evaluation"] = Task(evaluate, (graph["data"].args[0], out_dir), {"processes": processes}, after=trained)
    return graph


def order(graph: dict) -> list:
    """The keys in an order where every task comes after the tasks it waits for; refuses a cycle or a missing key."""
    done, out = set(), []

    def visit(key, path=()):
        if key in done:
            return
        if key in path:
            raise ValueError(f"graph: a cycle through {' -> '.join((*path, key))}")
        if key not in graph:
            raise ValueError(f"graph: {path[-1]!r} waits for {key!r}, which is not a task")
        for dep in graph[key].after:
            visit(dep, (*path, key))
        done.add(key)
        out.append(key)

    for key in graph:
        visit(key)
    return out


def _call(fn, args: tuple, kwargs: dict, threads: int, *after):
    """A task as a worker runs it: with `threads` torch threads, handed the results it waited for."""
    from ..runtime import configure_threads

    configure_threads(threads)
    return fn(*args, *after, **kwargs)


def run(graph: dict, client=None, threads: int = 1) -> dict:
    """Run every task: here in dependency order (client None), or on a Dask distributed client, each task as soon
    as the tasks it waits for are done. {key: result}; a failed task raises its error."""
    keys = order(graph)
    t0 = time.perf_counter()
    if client is None:
        results = {}
        for key in keys:
            task = graph[key]
            results[key] = _call(task.fn, task.args, task.kwargs, threads, *(results[d] for d in task.after))
            logger.info(f"{key}: done ({time.perf_counter() - t0:.0f} s so far)")
        return results
    from distributed import as_completed

    run_id = uuid.uuid4().hex[:8]  # a rerun on the same client is a new run, not a lookup of the last one
    futures = {}
    for key in keys:
        task = graph[key]
        futures[key] = client.submit(_call, task.fn, task.args, task.kwargs, threads,
                                     *(futures[d] for d in task.after), key=f"{key}-{run_id}", pure=False)
    names = {f.key: key for key, f in futures.items()}
    for future in as_completed(list(futures.values())):
        future.result()  # raises a failed task's error here
        logger.info(f"{names[future.key]}: done ({time.perf_counter() - t0:.0f} s so far)")
    return {key: f.result() for key, f in futures.items()}


@contextlib.contextmanager
def local_client(workers: int | None = None):
    """A Dask client on a local cluster of `workers` processes (default: one per core), one thread each, closed
    on leaving. Its workers may start processes of their own (not daemonic), so the evaluation task runs the main
    job's two processes."""
    import dask
    from distributed import Client, LocalCluster

    workers = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.worker.daemon": False}):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            with Client(cluster) as client:
                yield client
