"""The data-diversity study (`studies.diversity`): its datasets are narrower as they say, its policies are named by
what they are, its task graph builds what is missing, and its report follows from the runs."""
import json
from pathlib import Path
from dataclasses import asdict, replace

import numpy as np
import pytest

from tdcr_lite.collect import session_plans
from tdcr_lite.paper import artefacts, config, retrain
from studies import diversity, seeds
from tests.test_seeds import fake_closed_loop, fake_runs


def test_each_narrower_dataset_changes_only_what_it_says():
    spec = diversity.DATASETS
    assert spec["shipped"].shipped and not spec["circles"].shipped and not spec["third_of_sessions"].shipped
    changed = {k for k, v in asdict(spec["circles"].collection).items() if v != getattr(config.COLLECTION, k)}
    assert changed == {"path_types"} and spec["circles"].collection.path_types == ("circle",)
    assert spec["third_of_sessions"].collection is None
    assert len(spec["third_of_sessions"].sessions) == config.COLLECTION.n_sessions // 3


def test_a_circles_collection_has_only_circles():
    plans = session_plans(replace(diversity.DATASETS["circles"].collection, n_sessions=4, duration_s=10.0))
    assert {piece.path_type for _, pieces, _ in plans for piece in pieces} == {"circle"}


def test_the_subset_is_the_shipped_datasets_sessions_bit_for_bit(tmp_path):
    from tdcr_lite import data

    sessions = diversity.DATASETS["third_of_sessions"].sessions
    path = diversity.ensure_subset(tmp_path / "subset.npz", sessions)
    subset, shipped = data.load(path), data.load(artefacts.path(artefacts.DATASET))
    assert subset.session_ids == list(sessions)
    for name, a in subset.arrays().items():
        assert np.array_equal(a, getattr(shipped.select(sessions), name)), name
    assert subset.meta["subset_of"] == shipped.fingerprint() and len(subset.meta["pieces"]) == len(sessions)
    assert subset.meta["sessions"][-1] == shipped.meta["sessions"][sessions[-1]]
    mtime = Path(path).stat().st_mtime_ns
    diversity.ensure_subset(path, sessions)  # there already: left as it is
    assert Path(path).stat().st_mtime_ns == mtime


def test_every_policy_is_named_by_its_configuration_and_its_datasets_surrogate():
    specs = diversity.checkpoints()
    assert len(specs) == len(diversity.DATASETS) * len(diversity.ARMS) * len(diversity.SEEDS)
    assert len({str(path) for path, *_ in specs.values()}) == len(specs)  # one file each
    study = seeds.checkpoints()
    for (name, arm, seed), (path, pcfg, tcfg, label) in specs.items():
        if diversity.DATASETS[name].shipped:  # the seed study's own policies
            assert (path, label) == (study[arm, seed][0], "gru")
        else:
            assert label == f"gru:{name}" and str(path).startswith(diversity.DIRECTORY)
            assert (pcfg, replace(tcfg, seed=0)) == (study[arm, 0][1], study[arm, 0][2])  # the shipped configuration
            assert tcfg.seed == seed


def test_the_graph_builds_each_narrower_dataset_then_its_surrogate_then_a_stack_per_arm(tmp_path, monkeypatch):
    monkeypatch.setattr(diversity, "DIRECTORY", str(tmp_path))
    graph = diversity.training_graph()
    assert retrain.order(graph)  # no cycle, no missing key
    for name in ("circles", "third_of_sessions"):
        tasks = {k: t for k, t in graph.items() if k.startswith(f"{name}/")}
        data, sur = f"{name}/data", f"{name}/surrogate-gru:{name}"
        if name == "circles":
            assert graph[data].fn is retrain.ensure_dataset and graph[data].kwargs == {"command": "tdcr-lite diversity --train"}
            assert graph[data].args == (str(tmp_path / f"{name}.npz"), diversity.DATASETS[name].collection)
        else:
            assert graph[data].fn is diversity.ensure_subset
            assert graph[data].args == (str(tmp_path / f"{name}.npz"), diversity.DATASETS[name].sessions)
        assert graph[sur].after == (data,) and graph[sur].args[0] == str(tmp_path / f"{name}.npz")
        stacks = [t for k, t in tasks.items() if k not in (data, sur)]
        assert len(stacks) == len(diversity.ARMS)
        for task in stacks:
            assert task.after == (sur,)
            members = task.args[1]
            assert len(members) == len(diversity.SEEDS) and task.args[2][f"gru:{name}"] == str(tmp_path / f"surrogate_{name}.pt")
    assert diversity.training_graph(names=["circles"]).keys() == {k for k in graph if k.startswith("circles/")}


def test_nothing_to_build_when_every_file_is_there(tmp_path, monkeypatch):
    monkeypatch.setattr(diversity, "DIRECTORY", str(tmp_path))
    for name in ("circles", "third_of_sessions"):
        (tmp_path / f"surrogate_{name}.pt").write_bytes(b"")
    for path, *_ in diversity.checkpoints().values():
        if str(path).startswith(str(tmp_path)):
            (tmp_path / path).write_bytes(b"")
    # every file there counts as trained (what `training.trained` checks is tested with it)
    monkeypatch.setattr(diversity, "trained", lambda path, tcfg, pcfg=None: artefacts.path(path).exists())
    assert diversity.training_graph() == {}


def test_the_report_is_the_seed_studys_statistics_per_dataset():
    evaluated = {}
    for k, name in enumerate(diversity.DATASETS):
        for arm, level in zip(diversity.ARMS, (10.0, 10.0 + 10.0 * k)):  # the gap widens dataset by dataset
            for seed in diversity.SEEDS:
                runs = fake_runs(level, 1.0, 7 * k + seed)
                evaluated[f"{name} {arm} seed {seed}"] = {"sha256": "x", "runs": {s: runs for s in diversity.TEST_SETS}}
    per_set = seeds.by_test_set(evaluated)
    assert set(per_set) == set(diversity.TEST_SETS)
    stats = seeds.statistics(per_set["letters"], diversity.COMPARISONS)
    points = [stats["ratios"][name]["average"]["point"] for name in diversity.DATASETS]
    assert points[0] == pytest.approx(1.0, abs=0.15) and points[0] > points[1] > points[2]
    report = {"datasets": {n: {"label": d.label} for n, d in diversity.DATASETS.items()}, "seeds": list(diversity.SEEDS),
              "reach": {n: {s: {"start_median_mm": 1.0, "start_max_mm": 2.0} for s in diversity.TEST_SETS}
                        for n in diversity.DATASETS},
              "statistics": {s: seeds.statistics(runs, diversity.COMPARISONS) for s, runs in per_set.items()}}
    text = diversity.markdown(report)
    for name, d in diversity.DATASETS.items():
        assert d.label in text
    assert f"{points[2]:.2f} [" in text


def test_the_stage_reads_the_shipped_runs_from_the_seed_study_and_resumes_the_others(tmp_path, monkeypatch):
    """The stage's bookkeeping with two shipped checkpoints standing in for a narrower dataset's policies and the
    closed loop replaced by made-up runs."""
    calls = fake_closed_loop(monkeypatch)
    monkeypatch.setattr(diversity, "DATASETS", {k: diversity.DATASETS[k] for k in ("shipped", "circles")})
    monkeypatch.setattr(diversity, "COMPARISONS", {k: diversity.COMPARISONS[k] for k in ("shipped", "circles")})
    monkeypatch.setattr(diversity, "SEEDS", (0,))
    monkeypatch.setattr(diversity, "surrogate_path", lambda name: artefacts.path(artefacts.SURROGATE))
    monkeypatch.setattr(diversity, "reach", lambda name, family: {s: {"start_median_mm": 1.0, "start_max_mm": 2.0}
                                                                  for s in diversity.TEST_SETS})
    study = seeds.checkpoints()
    stand_in = {("circles", "augmented", 0): study["augmented", 1], ("circles", "non_augmented", 0): study["non_augmented", 1]}
    monkeypatch.setattr(diversity, "checkpoints", lambda: {**{("shipped", a, 0): study[a, 0] for a in diversity.ARMS},
                                                           **stand_in})
    report = diversity.stage(tmp_path)
    assert len(calls) == 2 * len(diversity.TEST_SETS)  # the narrower dataset's two policies ran, the shipped did not
    seed_runs = json.loads((artefacts.path(artefacts.FIGURES) / "seeds.json").read_text())["policies"]["augmented seed 0"]["runs"]["letters"]
    assert report["policies"]["shipped augmented seed 0"]["runs"]["letters"] == seed_runs
    assert set(report["statistics"]["family"]["ratios"]) == {"shipped", "circles"}
    diversity.stage(tmp_path, reuse=True)
    assert len(calls) == 2 * len(diversity.TEST_SETS)  # unchanged checkpoints: nothing ran again


def test_the_stored_study_is_the_seed_studys_runs_on_the_shipped_data_and_names_its_checkpoints():
    from tdcr_lite.policy import load_policy

    stored = json.loads((artefacts.path(artefacts.FIGURES) / "diversity.json").read_text())
    study = json.loads((artefacts.path(artefacts.FIGURES) / "seeds.json").read_text())["policies"]
    assert stored["checkpoints"] == {f"{n} {a} seed {s}": str(spec[0])
                                     for (n, a, s), spec in diversity.checkpoints().items()}
    for arm in diversity.ARMS:
        for seed in diversity.SEEDS:
            mine, theirs = stored["policies"][f"shipped {arm} seed {seed}"], study[f"{arm} seed {seed}"]
            assert mine["runs"] == {s: theirs["runs"][s] for s in diversity.TEST_SETS}
            path = diversity.checkpoints()["shipped", arm, seed][0]
            assert mine["sha256"] == theirs["sha256"] == load_policy(artefacts.path(path))[1]["sha256"]
    assert set(stored["statistics"]) == set(diversity.TEST_SETS)
    assert set(stored["statistics"]["letters"]["ratios"]) == set(diversity.DATASETS)
