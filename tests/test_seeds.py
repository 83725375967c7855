"""The seed study (`paper.seeds`): which checkpoints it uses, and its statistics on made-up runs."""
import numpy as np
import pytest

from tdcr_lite import trajectories
from tdcr_lite.paper import config, seeds


def fake_runs(level: float, spread: float, seed: int, reach=(5.0,)) -> list:
    """15 runs shaped like Table I's, errors around `level`."""
    rng = np.random.default_rng(seed)
    out = []
    for k, (name, speed) in enumerate((n, s) for s in trajectories.SPEEDS_MM_S for n in trajectories.LETTERS):
        out.append({"trajectory": name, "speed_mm_s": speed, "steps": 100 + 20 * k,
                    "position_mm": float(level + spread * rng.standard_normal()),
                    "orientation_deg": 1.0, "reach_position_mm": float(reach[k % len(reach)])})
    return out


def test_the_study_reuses_the_shipped_and_ablation_seeds_and_differs_only_in_the_seed():
    specs = seeds.checkpoints()
    assert len(specs) == len(seeds.ARMS) * len(seeds.SEEDS)
    assert specs["augmented", 0][0] == config.SHIPPED["augmented"][0]
    assert specs["non_augmented", 1][0] == config.ABLATION["non_augmented_seed1"][0]
    assert specs["augmented", 7][0].startswith(f"{config.POLICY_DIR}/policy_")  # named by content
    for (arm, seed), (_, pcfg, tcfg, kind) in specs.items():
        _, shipped_p, shipped_t = config.SHIPPED[arm]
        assert (pcfg, tcfg.seed, kind) == (shipped_p, seed, "gru")
        assert tcfg == shipped_t.__class__(**{**shipped_t.__dict__, "seed": seed})


def test_the_statistics_are_the_seed_means_with_intervals_that_hold_them():
    evaluated = {"augmented": {s: fake_runs(10.0, 1.0, s) for s in range(6)},
                 "non_augmented": {s: fake_runs(20.0, 1.0, 100 + s, reach=(5.0, 30.0, 5.0)) for s in range(6)}}
    stats = seeds.statistics(evaluated)
    for arm, level in (("augmented", 10.0), ("non_augmented", 20.0)):
        avg = stats["arms"][arm]["position_mm"]["average"]
        per_seed = [seeds.weighted(evaluated[arm][s]) for s in range(6)]
        assert avg["per_seed"] == pytest.approx(per_seed) and avg["mean"] == pytest.approx(np.mean(per_seed))
        assert min(per_seed) <= avg["interval"][0] <= avg["mean"] <= avg["interval"][1] <= max(per_seed)
        assert abs(avg["mean"] - level) < 1.5
    assert stats["arms"]["augmented"]["failed_holds"] == 0
    assert stats["arms"]["non_augmented"]["failed_holds"] == 6 * 5  # one run in three is 30 mm off
    assert stats["arms"]["non_augmented"]["seeds_with_a_failed_hold"] == 6
    ratio = stats["ratio_augmented_over_dataset_ref"]["average"]
    assert ratio["point"] == pytest.approx(stats["arms"]["augmented"]["position_mm"]["average"]["mean"]
                                           / stats["arms"]["non_augmented"]["position_mm"]["average"]["mean"])
    assert ratio["interval"][0] <= ratio["point"] <= ratio["interval"][1] < 1.0
    assert set(stats["ratio_augmented_over_dataset_ref"]) == {"23.0", "38.0", "58.0", "average"}
    again = seeds.statistics(evaluated)  # seeded: the same intervals
    assert again["ratio_augmented_over_dataset_ref"] == stats["ratio_augmented_over_dataset_ref"]


def test_two_equal_arms_give_a_ratio_interval_around_one():
    same = {s: fake_runs(15.0, 3.0, s) for s in range(10)}
    ratio = seeds.statistics({"augmented": same, "non_augmented": dict(same)})["ratio_augmented_over_dataset_ref"]
    assert all(r["interval"][0] < 1.0 < r["interval"][1] and r["point"] == pytest.approx(1.0) for r in ratio.values())


def test_the_stage_refuses_to_run_before_the_seeds_are_trained(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "POLICY_DIR", str(tmp_path / "none"))
    with pytest.raises(FileNotFoundError, match="not trained yet"):
        seeds.stage(tmp_path)


def test_the_augmentation_claim_follows_the_seed_intervals():
    from tdcr_lite.paper import claims

    assert claims.seed_verdict([(0.3, 0.6), (0.4, 0.7), (0.2, 0.5)]) == "reproduced"
    assert claims.seed_verdict([(0.3, 0.6), (0.4, 0.9), (0.2, 0.5)]) == "lower, not halved"
    assert claims.seed_verdict([(0.3, 0.6), (0.6, 1.2), (0.2, 0.5)]) == "not at every speed"
    evaluated = {"augmented": {s: fake_runs(10.0, 1.0, s) for s in range(6)},
                 "non_augmented": {s: fake_runs(20.0, 1.0, 100 + s) for s in range(6)}}
    report = {"statistics": seeds.statistics(evaluated)}
    results = {"table1": {"checks": {k: {"position_ratio_to_non_augmented": 0.9, "orientation_ratio_to_non_augmented": 1,
                                         "position_ratio_to_best_jacobian": 1, "best_jacobian": "jacobian_hybrid",
                                         "orientation_below_jacobian": True, "position_only_not_worse": True}
                                     for k in claims.SPEEDS},
                          "rows": {n: {k: {"orientation_deg": 1.0} for k in claims.SPEEDS}
                                   for n in ("augmented", "jacobian_hybrid")}}}
    row = claims.claims(results, seeds=report)[0]
    ratio = report["statistics"]["ratio_augmented_over_dataset_ref"]
    assert row["verdict"] == claims.seed_verdict([ratio[k]["interval"] for k in claims.SPEEDS]) == "reproduced"
    assert f"{ratio['23.0']['point']:.2f} [" in row["here"] and "over 6 and 6 training seeds" in row["why"]
    assert claims.claims(results)[0]["verdict"] == "not at every speed"  # one seed at 0.9


@pytest.mark.regenerates
def test_a_stored_seed_run_regenerates():
    """Seed 2 of each arm (trained as part of a stack) on the line at 58 mm/s, the shortest pair, as stored by
    `tdcr-lite seeds`: a seed checkpoint and its stored numbers belong together."""
    import json

    from tdcr_lite.deployment import load_controller
    from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, track
    from tdcr_lite.atomic import STORED_RELATIVE
    from tdcr_lite.paper.training import shipped_surrogate

    stored = json.loads(config.path("figures/seeds.json").read_text())
    model = shipped_surrogate()
    reference = trajectories.letter("line", 58.0)
    for arm in seeds.ARMS:
        run = next(r for r in stored["runs"][arm]["2"] if r["trajectory"] == "line" and r["speed_mm_s"] == 58.0)
        path = seeds.checkpoints()[arm, 2][0]
        live = track(load_controller(config.path(path), model), reference)
        assert live.position_mm == pytest.approx(run["position_mm"], rel=STORED_RELATIVE, abs=REPEAT_TOLERANCE_MM)
        assert live.reach_position_mm == pytest.approx(run["reach_position_mm"], rel=STORED_RELATIVE,
                                                       abs=REPEAT_TOLERANCE_MM)
