"""The seed study (`studies.seeds`): which checkpoints it uses, and its statistics on made-up runs."""
import json
from dataclasses import replace

import numpy as np
import pytest

from tdcr_lite import trajectories
from tdcr_lite.paper import artefacts, config
from studies import checkpoints, policy_stack, seeds
from tdcr_lite.paper.training import entry


def fake_runs(level: float, spread: float, seed: int, reach=(5.0,)) -> list:
    """15 runs shaped like Table I's, errors around `level`."""
    rng = np.random.default_rng(seed)
    out = []
    for k, (name, speed) in enumerate((n, s) for s in trajectories.SPEEDS_MM_S for n in trajectories.LETTERS):
        out.append({"trajectory": name, "speed_mm_s": speed, "steps": 100 + 20 * k,
                    "position_mm": float(level + spread * rng.standard_normal()),
                    "orientation_deg": 1.0, "reach_position_mm": float(reach[k % len(reach)])})
    return out


def fake_closed_loop(monkeypatch) -> list:
    """Replace the study's closed loop by made-up runs and its references by none; the list of the evaluation
    seeds of the calls, appended to as they come."""
    calls = []

    def fake(controller, refs, eval_seed):
        calls.append(eval_seed)
        return fake_runs(10.0 + len(calls), 1.0, len(calls))

    monkeypatch.setattr(seeds, "run_dicts", fake)
    monkeypatch.setattr(seeds, "references", lambda names: {n: ([], 0) for n in names})
    return calls


def test_the_study_reuses_the_shipped_and_ablation_seeds_and_differs_only_in_the_seed():
    specs = seeds.checkpoints()
    assert len(specs) == sum(len(a.seeds) for a in seeds.ARMS.values())
    assert specs["augmented", 0][0] == artefacts.CHECKPOINTS["augmented"]
    assert specs["non_augmented", 1][0] == artefacts.CHECKPOINTS["non_augmented_seed1"]
    assert specs["measured_ref", 0][0] == artefacts.CHECKPOINTS["measured_ref"]
    assert specs["augmented", 7][0].startswith(f"{checkpoints.CHECKPOINTS}/policy_")  # named by content
    assert specs["non_augmented_np250", 3][0].startswith(f"{checkpoints.CHECKPOINTS}/policy_")
    from tdcr_lite.paper import sweeps

    np250 = sweeps.sweep_configs()["np250"]  # Fig. 5's N_p = 250 point: the shipped alpha, not the study's
    assert specs["augmented_np250", 0][2] == replace(np250[2], action_weight=config.PAPER_HORIZON.augmented_action_weight)
    assert specs["augmented_memoryless", 0][0] == artefacts.CHECKPOINTS["augmented_memoryless"]
    assert specs["augmented_relative", 0][0] == artefacts.CHECKPOINTS["augmented_relative"]
    for (arm, seed), (_, pcfg, tcfg, kind) in specs.items():
        spec = seeds.ARMS[arm]
        _, shipped_p, shipped_t, shipped_kind = entry(spec.base)
        assert (pcfg, tcfg.seed, kind) == (shipped_p, seed, shipped_kind)
        assert tcfg == shipped_t.__class__(**{**shipped_t.__dict__, **spec.changes, "seed": seed})
    assert all(a in seeds.ARMS and b in seeds.ARMS for a, b in seeds.COMPARISONS.values())


def test_the_statistics_are_the_seed_means_with_intervals_that_hold_them():
    evaluated = {"augmented": {s: fake_runs(10.0, 1.0, s) for s in range(6)},
                 "non_augmented": {s: fake_runs(20.0, 1.0, 100 + s, reach=(5.0, 30.0, 5.0)) for s in range(6)}}
    stats = seeds.statistics(evaluated, {"augmented_over_dataset_ref": ("augmented", "non_augmented")})
    for arm, level in (("augmented", 10.0), ("non_augmented", 20.0)):
        avg = stats["arms"][arm]["position_mm"]["average"]
        per_seed = [seeds.weighted(evaluated[arm][s]) for s in range(6)]
        assert avg["per_seed"] == pytest.approx(per_seed) and avg["mean"] == pytest.approx(np.mean(per_seed))
        assert min(per_seed) <= avg["interval"][0] <= avg["mean"] <= avg["interval"][1] <= max(per_seed)
        assert abs(avg["mean"] - level) < 1.5
    assert stats["arms"]["augmented"]["failed_holds"] == 0
    assert stats["arms"]["non_augmented"]["failed_holds"] == 6 * 5  # one run in three is 30 mm off
    assert stats["arms"]["non_augmented"]["seeds_with_a_failed_hold"] == 6
    ratio = stats["ratios"]["augmented_over_dataset_ref"]["average"]
    assert ratio["point"] == pytest.approx(stats["arms"]["augmented"]["position_mm"]["average"]["mean"]
                                           / stats["arms"]["non_augmented"]["position_mm"]["average"]["mean"])
    assert ratio["interval"][0] <= ratio["point"] <= ratio["interval"][1] < 1.0
    assert set(stats["ratios"]) == {"augmented_over_dataset_ref"}  # only the comparison asked for
    assert set(stats["ratios"]["augmented_over_dataset_ref"]) == {"23.0", "38.0", "58.0", "average"}
    again = seeds.statistics(evaluated)  # seeded: the same intervals
    assert again["ratios"]["augmented_over_dataset_ref"] == stats["ratios"]["augmented_over_dataset_ref"]
    assert set(again["ratios"]) == {"augmented_over_dataset_ref"}  # the comparisons whose arms are there
    alone = seeds.statistics({"augmented": evaluated["augmented"]})  # an arm's interval ignores the other arms
    assert alone["arms"]["augmented"] == stats["arms"]["augmented"] and not alone["ratios"]


def test_two_equal_arms_give_a_ratio_interval_around_one():
    same = {s: fake_runs(15.0, 3.0, s) for s in range(10)}
    ratio = seeds.statistics({"augmented": same, "non_augmented": dict(same)})["ratios"]["augmented_over_dataset_ref"]
    assert all(r["interval"][0] < 1.0 < r["interval"][1] and r["point"] == pytest.approx(1.0) for r in ratio.values())


def test_the_stage_refuses_to_run_before_the_seeds_are_trained(tmp_path, monkeypatch):
    monkeypatch.setattr(artefacts, "POLICY_DIR", str(tmp_path / "none"))
    monkeypatch.setattr(checkpoints, "CHECKPOINTS", str(tmp_path / "none"))
    with pytest.raises(FileNotFoundError, match="not trained yet"):
        seeds.stage(tmp_path)


@pytest.mark.regenerates
@pytest.mark.parametrize("arm, test_set", [("augmented", "letters"), ("non_augmented", "letters"),
                                           ("non_augmented_np250", "letters"), ("augmented_np250", "letters"),
                                           ("augmented", "letters_robot2"), ("non_augmented", "family")])
def test_a_stored_seed_run_regenerates(arm, test_set):
    """Seed 2 of an arm (trained as part of a stack) on the shortest path of a test set at 58 mm/s, as stored by
    `tdcr-lite seeds`: a seed checkpoint and its stored numbers belong together, to the measured spread of its
    arm's runs (`seeds.relative_tolerance`; a batch of one rounds as another CPU does)."""
    from tdcr_lite import test_paths
    from tdcr_lite.atomic import STORED_RELATIVE
    from tdcr_lite.deployment import load_controller
    from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, track
    from studies.heldout import load_family
    from tdcr_lite.paper.training import shipped_surrogate

    stored = json.loads(artefacts.path("figures/seeds.json").read_text())["policies"][f"{arm} seed 2"]["runs"][test_set]
    run = min((r for r in stored if r["speed_mm_s"] == 58.0), key=lambda r: r["steps"])
    if test_set == "family":
        reference = test_paths.references([p for p in load_family() if p.name == run["trajectory"]], (58.0,))[0]
    else:
        reference = trajectories.letter(run["trajectory"], 58.0)
    path = seeds.checkpoints()[arm, 2][0]
    eval_seed = seeds.SECOND_EVAL_SEED if test_set == "letters_robot2" else seeds.EVAL_SEED
    live = track(load_controller(artefacts.path(path), shipped_surrogate()), reference, seed=eval_seed)
    rel = max(seeds.relative_tolerance(arm), STORED_RELATIVE)
    assert live.steps == run["steps"]
    assert live.position_mm == pytest.approx(run["position_mm"], rel=rel, abs=REPEAT_TOLERANCE_MM)
    assert live.reach_position_mm == pytest.approx(run["reach_position_mm"], rel=rel, abs=REPEAT_TOLERANCE_MM)


def test_an_interrupted_stage_resumes_and_reuse_keeps_only_unchanged_checkpoints(tmp_path, monkeypatch):
    """The stage's bookkeeping on two shipped policies, with the closed loop replaced by made-up runs."""
    calls = fake_closed_loop(monkeypatch)
    monkeypatch.setattr(seeds, "ARMS", {"augmented": seeds.Arm("augmented", (0, 1), "a"),
                                        "non_augmented": seeds.Arm("non_augmented", (0,), "b")})
    original = seeds.write_json

    def fail_after_the_first(path, obj, **kw):
        if path.name == seeds.PARTIAL and len(obj) == 2:
            raise KeyboardInterrupt
        return original(path, obj, **kw)

    monkeypatch.setattr(seeds, "write_json", fail_after_the_first)
    with pytest.raises(KeyboardInterrupt):
        seeds.stage(tmp_path)
    assert len(calls) == 2 and (tmp_path / seeds.PARTIAL).is_file()  # the first policy's runs kept
    monkeypatch.setattr(seeds, "write_json", original)
    report = seeds.stage(tmp_path)
    assert len(calls) == 4 and not (tmp_path / seeds.PARTIAL).exists()  # resumed: the other two ran
    assert set(report["statistics"]["letters"]["arms"]) == {"augmented", "non_augmented"}
    assert report["statistics"]["letters"]["arms"]["augmented"]["seeds"] == [0, 1]
    assert set(report["statistics"]["letters"]["ratios"]) == {"augmented_over_dataset_ref"}
    assert "## " + seeds.TEST_SETS["letters"] in (tmp_path / "seeds.md").read_text()
    seeds.stage(tmp_path, reuse=True)
    assert len(calls) == 4  # every checkpoint unchanged: nothing ran
    stored = json.loads((tmp_path / "seeds.json").read_text())
    stored["policies"]["augmented seed 1"]["sha256"] = "0" * 64  # as if that checkpoint had been retrained
    (tmp_path / "seeds.json").write_text(json.dumps(stored))
    seeds.stage(tmp_path, reuse=True)
    assert len(calls) == 5  # that one alone ran again


def test_a_seed_the_checkout_does_not_ship_keeps_its_stored_runs(tmp_path, monkeypatch):
    """A seed outside `Arm.shipped` whose checkpoint is not there stands as its stored runs; without them it is a
    policy not trained yet; a shipped seed whose file is missing is never stood in for."""
    calls = fake_closed_loop(monkeypatch)
    arms = {"augmented": seeds.Arm("augmented", (0, 1), "a", shipped=(0,)),
            "non_augmented": seeds.Arm("non_augmented", (0,), "b")}
    monkeypatch.setattr(seeds, "ARMS", arms)
    seeds.stage(tmp_path)
    assert len(calls) == 3
    real = seeds.checkpoints

    def without(*missing):  # the checkouts where these policies' files are not there
        return lambda: {k: ((str(tmp_path / "gone.pt"), *v[1:]) if k in missing else v) for k, v in real().items()}

    monkeypatch.setattr(seeds, "checkpoints", without(("augmented", 1)))
    report = seeds.stage(tmp_path, reuse=True)
    assert len(calls) == 3 and report["statistics"]["letters"]["arms"]["augmented"]["seeds"] == [0, 1]
    assert report["not_shipped"] == ["augmented seed 1"]
    with pytest.raises(FileNotFoundError, match="gone.pt: not trained yet"):
        seeds.stage(tmp_path)  # no stored runs to stand for it
    monkeypatch.setattr(seeds, "checkpoints", without(("augmented", 0)))
    with pytest.raises(FileNotFoundError, match="gone.pt: not trained yet"):
        seeds.stage(tmp_path, reuse=True)  # a shipped seed's stored runs never stand for its file


def test_a_seed_the_checkout_does_not_ship_trains_only_without_stored_runs(tmp_path, monkeypatch):
    arms = {"augmented": seeds.Arm("augmented", (7, 8), "a", shipped=(7,))}  # seeds without a shipped name
    monkeypatch.setattr(seeds, "ARMS", arms)
    monkeypatch.setattr(artefacts, "POLICY_DIR", str(tmp_path))  # neither seed's file is there
    monkeypatch.setattr(checkpoints, "CHECKPOINTS", str(tmp_path))

    def trains(stored):
        monkeypatch.setattr(seeds, "stored_runs", lambda: stored)
        from tdcr_lite.paper import retrain

        return sorted(name for key, task in seeds.training_graph().items() if key.startswith(retrain.POLICY_PREFIX)
                      for name in task.args[1])

    assert trains({}) == ["augmented seed 7", "augmented seed 8"]
    assert trains({"augmented seed 8": {}, "augmented seed 7": {}}) == ["augmented seed 7"]  # a shipped seed trains


def test_the_breakdown_splits_the_difference_into_failed_holds_and_tracking():
    """Made-up runs on the letters: Dataset Ref fails the hold on R and B (reach 30 mm, error 40 mm) and tracks
    like the augmented policy elsewhere, so the whole difference is the failed holds."""
    from tdcr_lite import data
    from studies import breakdown
    from studies.heldout import load_family

    def runs(bad: bool) -> list:
        out = []
        for speed in trajectories.SPEEDS_MM_S:
            for name in trajectories.LETTERS:
                fail = bad and name in ("R", "B")
                out.append({"trajectory": name, "speed_mm_s": speed, "steps": 100, "orientation_deg": 1.0,
                            "position_mm": 40.0 if fail else 10.0, "reach_position_mm": 30.0 if fail else 5.0})
        return out

    policies = {f"augmented seed {s}": {"sha256": "", "runs": {"letters": runs(False)}} for s in range(3)}
    policies.update({f"non_augmented seed {s}": {"sha256": "", "runs": {"letters": runs(s < 2)}} for s in range(3)})
    dataset = data.load(artefacts.path(artefacts.DATASET))
    tab = breakdown.breakdown({"policies": policies}, load_family(), dataset)
    assert set(tab["sets"]) == {"letters"}
    letters = tab["sets"]["letters"]
    assert letters["groups"]["all"]["difference"]["held_mm"] == pytest.approx(0.0)  # tracking: no difference
    assert letters["groups"]["all"]["difference"]["all_mm"] == pytest.approx(30.0 * (2 / 5) * (2 / 3))
    r = letters["paths"]["R"]
    assert r["non_augmented"]["failed_holds"] == pytest.approx(2 / 3) and r["augmented"]["failed_holds"] == 0
    assert r["difference"]["all_mm"] == pytest.approx(20.0) and r["difference"]["held_mm"] == pytest.approx(0.0)
    assert letters["paths"]["O"]["difference"]["all_mm"] == pytest.approx(0.0)
    starts = {p: v["start_from_home_mm"] for p, v in letters["paths"].items()}
    assert min(starts.values()) == pytest.approx(breakdown.NEAR_START_MM) and max(starts.values()) < 80
    assert all(0 <= v["start_from_data_mm"] < 20 for v in letters["paths"].values())  # the data cover the letters
    assert "| R |" in breakdown.markdown(tab)


def test_the_training_graph_trains_each_missing_arm_as_one_stack_through_the_shipped_surrogates(tmp_path, monkeypatch):
    from tdcr_lite.paper import retrain

    assert [k for k in seeds.training_graph() if k != "data"] == []  # every checkpoint is there: nothing to train
    monkeypatch.setattr(artefacts, "POLICY_DIR", str(tmp_path))  # as if none of the tracked seeds were there
    monkeypatch.setattr(checkpoints, "CHECKPOINTS", str(tmp_path))
    graph = seeds.training_graph()
    assert not any(k.startswith("surrogate-") for k in graph)  # the shipped surrogates are used as they are
    tasks = {k: t for k, t in graph.items() if k.startswith(retrain.POLICY_PREFIX)}
    shipping = [arm for arm, a in seeds.ARMS.items() if any(a.ships(seed) for seed in a.seeds)]
    assert len(tasks) == len(shipping)  # one stack per arm with a shipped seed: the stored runs stand for the rest
    for task in tasks.values():
        group = task.args[1]
        arms = {name.rsplit(" seed ", 1)[0] for name in group}
        assert len(arms) == 1 and task.after == ("data",) and task.fn is policy_stack.train_stack_task
        assert all(str(path).startswith(str(tmp_path)) for path, *_ in group.values())
        assert task.args[2]["gru"] == str(artefacts.path(artefacts.SURROGATE))
    assert retrain.order(graph)[0] == "data"


def test_each_arms_numbers_repeat_at_their_measured_spread():
    """The arms trained at a chaotic N_p (their runs, statistics and ratios) get the loose tolerance, the others
    the N_p = 100 runs' spread, every other number none."""
    assert seeds.chaotic_arm("augmented_np250") and seeds.chaotic_arm("augmented_memoryless_np250")
    assert seeds.chaotic_arm("augmented_np250_np100_alpha")
    assert not seeds.chaotic_arm("augmented") and not seeds.chaotic_arm("position_only")
    loose, tight = (seeds.TOLERANCE_FACTOR * s for s in (seeds.CHAOTIC_SPREAD, seeds.RUN_SPREAD))
    assert seeds.arms_of(("policies", "non_augmented_np250 seed 7", "runs", "letters", 3, "position_mm")) \
        == ("non_augmented_np250",)
    assert seeds.arms_of(("statistics", "family", "arms", "augmented_np250", "position_mm", "average", "mean")) \
        == ("augmented_np250",)
    assert seeds.arms_of(("statistics", "letters", "ratios", "augmented_np250_over_np100", "average", "point")) \
        == ("augmented_np250", "augmented")
    assert seeds.arms_of(("hold_failure_mm",)) == () and seeds.arms_of(("statistics", "letters", "bootstrap")) == ()
    ratio = ("statistics", "letters", "ratios", "augmented_np250_over_np100", "average", "point")
    assert seeds.stored_repeats(ratio, 1.0, 1.0 + 0.9 * loose) and not seeds.stored_repeats(ratio, 1.0, 1.0 + 1.1 * loose)
    run = ("policies", "augmented seed 3", "runs", "letters", 0, "position_mm")
    assert seeds.stored_repeats(run, 10.0, 10.0 * (1 + 0.9 * tight))
    assert not seeds.stored_repeats(run, 10.0, 10.0 * (1 + 1.1 * tight))
    assert not seeds.stored_repeats(("hold_failure_mm",), 20.0, 20.001)
    assert seeds.RUN_SPREAD < seeds.CHAOTIC_SPREAD


def test_seed_tunings_n_p_250_candidates_are_chaotic_and_its_n_p_100_references_not():
    from studies import seed_tuning

    assert seed_tuning.chaotic(("policies", "augmented 0.0003704 1", "runs", 2, "position_mm"))
    assert not seed_tuning.chaotic(("policies", seed_tuning.reference_name("augmented", 1), "runs", 2, "position_mm"))
    assert not seed_tuning.chaotic(("policies", seed_tuning.reference_name("position_only", 0), "runs", 0, "steps"))
    assert seed_tuning.chaotic(("choice", "non_augmented", "candidates", "0.0001235", "mean"))
    assert not seed_tuning.chaotic(("choice", "non_augmented", "reference", "mean"))
    assert not seed_tuning.chaotic(("seeds", 0))
    loose, tight = (seeds.TOLERANCE_FACTOR * s for s in (seeds.CHAOTIC_SPREAD, seeds.RUN_SPREAD))
    candidate = ("choice", "augmented", "candidates", "0.0003704", "mean")
    reference = ("policies", seed_tuning.reference_name("augmented", 1), "runs", 2, "position_mm")
    assert seed_tuning.stored_repeats(candidate, 8.0, 8.0 * (1 + 0.9 * loose))
    assert not seed_tuning.stored_repeats(candidate, 8.0, 8.0 * (1 + 1.1 * loose))
    assert seed_tuning.stored_repeats(reference, 8.0, 8.0 * (1 + 0.9 * tight))
    assert not seed_tuning.stored_repeats(reference, 8.0, 8.0 * (1 + 1.1 * tight))
    assert not seed_tuning.stored_repeats(("horizon_steps",), 250.0, 250.01)  # not a run: exactly


def test_the_tolerances_are_the_largest_spreads_the_stored_measurement_found():
    """seeds.RUN_SPREAD and CHAOTIC_SPREAD are figures/seed_kernel_spread.json's largest run differences (two
    digits), over arms at N_p = 100 and at a chaotic N_p, the headline's pair at both over all its seeds."""
    measured = json.loads(artefacts.path("figures/seed_kernel_spread.json").read_text())["arms"]
    for arm in ("augmented", "non_augmented", "augmented_np250", "non_augmented_np250"):
        assert measured[arm]["seeds"] == list(seeds.ARMS[arm].seeds), arm
    tight = max(m["run_max_relative"] for arm, m in measured.items() if not seeds.chaotic_arm(arm))
    loose = max(m["run_max_relative"] for arm, m in measured.items() if seeds.chaotic_arm(arm))
    assert seeds.RUN_SPREAD == pytest.approx(tight, rel=0.01) and seeds.CHAOTIC_SPREAD == pytest.approx(loose, rel=0.01)


def test_the_shipped_policies_train_at_a_horizon_whose_runs_repeat_and_the_stored_spread_says_why():
    """N_p = 250 tracks better over seeds, but its closed loops are chaotic on this robot: Table I, the figures and
    the course ship an N_p below the chaotic ones (`config._train`'s comment). Fails when a shipped policy moves to
    a chaotic N_p, or when a new measurement finds the N_p = 250 runs no longer far less repeatable."""
    from tdcr_lite.paper.sweeps import CHAOTIC_N_P

    for name, tcfg in {n: s.train for n, s in {**config.SHIPPED, **config.ABLATION}.items()}.items():
        assert tcfg.horizon_steps < min(CHAOTIC_N_P), name
    measured = json.loads(artefacts.path("figures/seed_kernel_spread.json").read_text())["arms"]
    spread = {arm: measured[arm]["run_max_relative"] for arm in ("augmented", "augmented_np250")}
    assert spread["augmented_np250"] > 100 * spread["augmented"]


def test_the_docs_draw_the_arms_in_the_studys_order():
    from tdcr_lite.paper.doc_tables import SEED_ARM_ROWS

    assert SEED_ARM_ROWS == tuple(seeds.ARMS)
