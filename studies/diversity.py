"""When does augmentation pay? The headline pair trained on narrower data.

The seed study (`studies.seeds`) compares the augmented policy with Dataset Ref trained on the shipped dataset,
whose sessions pass within a few mm of every test path's start. Section III's argument for augmentation is the
distance between the references a policy is trained on and those it must track; this study narrows the data and
asks whether the gap between the two widens.

Chosen before any of its results was seen, and not changed after:
- DATASETS. The shipped dataset; "circles": the shipped collection with one path type, circles (no corners, no
  straight pieces but the transits between pieces, no holds), collected with the shipped seed and session count
  (`collect`); "third_of_sessions": the shipped dataset's first 13 of its 40 sessions (the same coverage of the
  plane, a third of the data). Each narrower dataset gets its own GRU surrogate, of the shipped configuration and
  training (`config.GRU`, `config.SURROGATE_TRAIN`). The shipped path types over a third of the plane (the
  pieces' offsets and sizes / 3) were the first choice for the second dataset; its collection cannot place the
  pieces clear of the test paths within that third (`collect`'s exclusion rule: "no placement of a segment in 100
  tries"), so it was replaced by a third of the sessions before anything was trained.
- ARMS: the augmented policy and Dataset Ref in their configurations at N_p = 100 (`config.SHIPPED_HORIZON`: alpha,
  N_p and the rest as one-seed tuning chose them on the shipped data; a lab with narrower data would not know to
  retune either), training seeds SEEDS. On the shipped dataset their runs are the seed study's for the same
  seeds (`figures/seeds.json`).
- TEST_SETS: the letters (Table I's pairs) and the held-out family, on Table I's evaluation robot.
- The statistics are the seed study's (`seeds.statistics`): seed means with bootstrap intervals, the paired
  interval of the ratio, failed holds.

The narrower datasets, their surrogates and policies are not shipped (data_sample/ holds only what the course and the main job load):
`tdcr-lite diversity --train` builds them in DIRECTORY (the task graph of `retrain`, resumable), and
figures/diversity.json keeps each policy's weight digest and runs, so the stored numbers are read without them
and a retrain's policies are told apart from the stored ones by their digests.
"""
from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from tdcr_lite import data, surrogate
from tdcr_lite.atomic import atomic_write, read_json, write_json
from tdcr_lite.collect import CollectionConfig
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import stored_repeats
from tdcr_lite.paper import artefacts, config
from tdcr_lite.paper.coverage import tip_distance_mm
from tdcr_lite.paper.doc_tables import cell, ratio_cell
from tdcr_lite.paper.training import entry, trained

from . import resumable, seeds
from .checkpoints import entry as study_entry
from .policy_stack import stack_graph

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DataSpec:
    """One dataset of the study: collected anew (collection), or the shipped dataset's sessions (sessions: their
    ids; None: all of them), and what it narrows."""
    label: str
    collection: CollectionConfig | None = None
    sessions: tuple | None = None

    @property
    def shipped(self) -> bool:
        """The shipped dataset as it is."""
        return self.collection is None and self.sessions is None


SUBSET_SESSIONS = tuple(range(13))  # a third of the shipped 40 sessions, rounded down
DATASETS = {
    "shipped": DataSpec("the shipped dataset (7 path types, 40 sessions)"),
    "circles": DataSpec("circles only (40 sessions)", collection=replace(config.COLLECTION, path_types=("circle",))),
    "third_of_sessions": DataSpec("a third of the sessions (13 of the 40)", sessions=SUBSET_SESSIONS),
}
ARMS = ("augmented", "non_augmented")  # (with augmentation, without): the headline's pair, `config.SHIPPED` names
SEEDS = (0, 1, 2)
TEST_SETS = ("letters", "family")
DIRECTORY = "build/diversity"  # the narrower datasets, their surrogates and policies (untracked, rebuilt by --train)
COMMAND = "tdcr-lite diversity"


def data_path(name: str) -> Path:
    """The dataset file of DATASETS[name]."""
    return artefacts.path(artefacts.DATASET) if DATASETS[name].shipped else artefacts.path(DIRECTORY) / f"{name}.npz"


def surrogate_label(name: str) -> str:
    """The surrogate a policy of DATASETS[name] trains through, as `registry` names it ("gru": the shipped one)."""
    return "gru" if DATASETS[name].shipped else f"gru:{name}"


def surrogate_path(name: str) -> Path:
    """The GRU surrogate checkpoint trained on DATASETS[name]."""
    return artefacts.path(artefacts.SURROGATE) if DATASETS[name].shipped else artefacts.path(DIRECTORY) / f"surrogate_{name}.pt"


def ensure_subset(out, sessions) -> str:
    """The shipped dataset's `sessions` at out (written if missing, its meta's per-session records cut to them and
    the selection recorded); its path."""
    if not Path(out).exists():
        shipped = data.load(artefacts.path(artefacts.DATASET))
        subset = shipped.select(sessions)
        meta = dict(subset.meta, command=f"{COMMAND} --train", subset_of=shipped.fingerprint(),
                    subset_sessions=list(sessions))
        for per_session in ("sessions", "pieces"):
            meta[per_session] = [meta[per_session][shipped.session_ids.index(s)] for s in sessions]
        data.save(replace(subset, meta=meta), out)
    return str(out)


def checkpoints() -> dict:
    """{(dataset, arm, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate label)} of every policy of the
    study: on the shipped dataset the seed study's, on a narrower one its file in DIRECTORY (`registry`)."""
    out = {}
    for name in DATASETS:
        for arm in ARMS:
            _, pcfg, tcfg, _ = entry(arm)
            for seed in SEEDS:
                out[name, arm, seed] = study_entry(pcfg, replace(config.SHIPPED_HORIZON.applied(tcfg), seed=seed),
                                                      surrogate_label(name), directory=DIRECTORY)
    return out


def training_graph(names=None) -> dict:
    """The task graph (`retrain.Task`s) that builds what is missing of the narrower datasets (of `names`, default
    all): per dataset its collection, its surrogate, then one stack per arm; keys "<dataset>/<task>"."""
    from tdcr_lite.paper.retrain import Task, ensure_dataset

    out = {}
    specs = checkpoints()
    for name, spec in DATASETS.items():
        if spec.shipped or (names is not None and name not in names):
            continue
        todo = {f"{name} {arm} seed {seed}": specs[name, arm, seed] for arm in ARMS for seed in SEEDS
                if not trained(specs[name, arm, seed][0], specs[name, arm, seed][2], specs[name, arm, seed][1])}
        if not todo and surrogate_path(name).exists():
            continue
        g = stack_graph(data_path(name), policies=todo,
                        surrogates={surrogate_label(name): (surrogate_path(name), config.GRU)})
        g["data"] = (Task(ensure_subset, (str(data_path(name)), spec.sessions)) if spec.collection is None else
                     Task(ensure_dataset, (str(data_path(name)), spec.collection), {"command": f"{COMMAND} --train"}))
        out.update({f"{name}/{key}": replace(task, after=tuple(f"{name}/{d}" for d in task.after))
                    for key, task in g.items()})
    return out


def train(names=None, client=None) -> dict:
    """Build (or resume) what is missing: `training_graph` here, one task after another (client None), or on a
    Dask distributed client."""
    from tdcr_lite.paper.retrain import run

    return run(training_graph(names), client)


def evaluate(done: dict | None = None, on_policy=None, names=None) -> dict:
    """Every policy of the narrower datasets (of `names`, default all) on TEST_SETS on the robot; on the shipped
    dataset the seed study's stored runs. {"<dataset> <arm> seed <seed>": {"sha256", "runs": {set: [run dict]}}}.
    done: such a map from an earlier run; a policy whose digest is there unchanged keeps its runs.
    FileNotFoundError, before anything runs, naming what is not trained yet."""
    specs = {k: v for k, v in checkpoints().items() if names is None or k[0] in names}
    missing = [str(artefacts.path(path)) for path, pcfg, tcfg, _ in specs.values() if not trained(path, tcfg, pcfg)]
    if missing:
        raise FileNotFoundError(f"{', '.join(missing)}: not trained yet ({COMMAND} --train)")
    stored = read_json(artefacts.path(artefacts.FIGURES) / "seeds.json")["policies"]
    out, paths, datasets = {}, {}, {}
    # the shipped dataset's policies stand as the seed study's runs (first, as DATASETS orders them)
    for (name, arm, seed), (path, *_) in specs.items():
        key = f"{name} {arm} seed {seed}"
        if not DATASETS[name].shipped:
            paths[key], datasets[key] = artefacts.path(path), name
            continue
        digest, theirs = resumable.digest(artefacts.path(path)), stored[f"{arm} seed {seed}"]
        if theirs["sha256"] != digest:
            raise ValueError(f"figures/seeds.json: '{arm} seed {seed}' was evaluated from other weights than "
                             f"{path} holds; rerun tdcr-lite seeds first")
        out[key] = {"sha256": digest, "runs": {s: theirs["runs"][s] for s in TEST_SETS}}
    sets = {}  # the test sets' references, built when the first policy runs (the family's take a minute)

    def run(key, path):
        if not sets:
            sets.update(seeds.references(TEST_SETS))
        t0 = time.perf_counter()
        controller = load_controller(path, surrogate.load(surrogate_path(datasets[key]))[0])
        runs = {s: seeds.run_dicts(controller, *sets[s]) for s in TEST_SETS}
        logger.info(f"  {key:34s} " + ", ".join(f"{s} {seeds.weighted(r):6.2f} mm" for s, r in runs.items())
            + f" ({time.perf_counter() - t0:.0f} s)")
        return {"runs": runs}

    return resumable.evaluate_each(paths, run, done, on_policy, out=out)


def arm_name(name: str, arm: str) -> str:
    return f"{name} {arm}"


COMPARISONS = {name: (arm_name(name, ARMS[0]), arm_name(name, ARMS[1])) for name in DATASETS}


def reach(name: str, family: list) -> dict:
    """How near DATASETS[name] comes to the test paths: each start's distance (mm) to its nearest noise-free tip,
    median and max per test set, and the share of starts beyond 20 mm (the hold's failure threshold)."""
    from .breakdown import starts

    dataset, where = data.load(data_path(name)), starts(family)
    out = {}
    for s in TEST_SETS:
        points = np.stack([p for _, p in where[s].values()])
        d = tip_distance_mm(points, dataset)
        out[s] = {"start_median_mm": float(np.median(d)), "start_max_mm": float(d.max()),
                  "starts_beyond_hold_threshold": float((d > seeds.HOLD_FAILURE_MM).mean())}
    out["fingerprint"] = dataset.fingerprint()
    return out


def markdown(report: dict) -> str:
    """Per test set, each dataset's two arms (mean [interval] over seeds, failed holds), their ratio and how near
    the data come to the starts."""
    lines = []
    for s in TEST_SETS:
        stats = report["statistics"][s]
        lines += [f"## {seeds.TEST_SETS[s]}", "", "Position error (mm), average over the three speeds, mean over "
                  f"training seeds {', '.join(map(str, report['seeds']))} [95 % bootstrap interval]; starts: the "
                  "test paths' starts' distance to the nearest logged tip, median / max (mm):", "",
                  "| dataset | augmented | failed holds | Dataset Ref | failed holds | augmented / Dataset Ref "
                  "| starts from the data (mm) |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for name in seeds.in_order(report["datasets"], DATASETS):  # the study's order (a stored file sorts keys)
            a, b = (stats["arms"][arm_name(name, arm)] for arm in ARMS)
            r, near = stats["ratios"][name]["average"], report["reach"][name][s]
            lines.append(f"| {report['datasets'][name]['label']} | {cell(a['position_mm']['average'])} | "
                         f"{a['failed_holds']} of {a['runs']} | {cell(b['position_mm']['average'])} | "
                         f"{b['failed_holds']} of {b['runs']} | {ratio_cell(r)} | "
                         f"{near['start_median_mm']:.1f} / {near['start_max_mm']:.1f} |")
        lines.append("")
    lines += ["A failed hold: more than {:g} mm from the first pose at the end of the 8 s hold.".format(
        report["statistics"]["letters"]["hold_failure_mm"])]
    return "\n".join(lines) + "\n"


PARTIAL = "diversity.partial.json"


def stage(out_dir=None, reuse: bool = False) -> dict:
    """Evaluate every policy of the study; write out_dir/diversity.{json,md} (default figures/). An interrupted
    run resumes from out_dir/diversity.partial.json; reuse keeps each stored run whose checkpoint is unchanged."""
    from .heldout import load_family

    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    family = load_family()  # before the evaluation: a damaged family file is named now
    done = resumable.resume(out / PARTIAL, out / "diversity.json", reuse)
    evaluated = evaluate(done, on_policy=lambda so_far: write_json(out / PARTIAL, so_far))
    report = {"command": COMMAND,
              "datasets": {name: {"label": d.label, "sessions": None if d.sessions is None else list(d.sessions),
                                  "collection": None if d.collection is None else  # what differs from the shipped
                                  {k: v for k, v in asdict(d.collection).items() if v != getattr(config.COLLECTION, k)}}
                           for name, d in DATASETS.items()},
              "arms": list(ARMS), "seeds": list(SEEDS), "test_sets": list(TEST_SETS),
              "checkpoints": {f"{n} {a} seed {s}": str(spec[0]) for (n, a, s), spec in checkpoints().items()},
              "reach": {name: reach(name, family) for name in DATASETS},
              "policies": evaluated,
              "statistics": {s: seeds.statistics(runs, COMPARISONS) for s, runs in seeds.by_test_set(evaluated).items()}}
    write_json(out / "diversity.json", report, repeats=stored_repeats)
    with atomic_write(out / "diversity.md", "w") as f:
        f.write(f"# When augmentation pays: the headline pair on narrower data (`{COMMAND}`)\n\n"
                + markdown(read_json(out / "diversity.json")))
    resumable.finish(out / PARTIAL)
    for name in DATASETS:
        r = report["statistics"]["letters"]["ratios"][name]["average"]
        logger.info(f"  {name}: augmented / Dataset Ref {r['point']:.2f} [{r['interval'][0]:.2f}, {r['interval'][1]:.2f}]")
    return report
