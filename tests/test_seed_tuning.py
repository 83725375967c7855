"""alpha over training seeds at the paper's N_p: the candidates' names, the rule that chooses, its table."""
import json
from dataclasses import replace

import pytest

from tdcr_lite.paper import artefacts, config, training

from studies import tuning

from studies import seed_tuning, seeds
from studies.checkpoints import CHECKPOINTS


def test_each_candidate_is_a_shipped_configuration_with_its_field_n_p_and_seed_set():
    specs = seed_tuning.checkpoints()
    assert len(specs) == sum(len(a) for a in seed_tuning.CANDIDATES.values()) * len(seed_tuning.SEEDS)
    study = seeds.checkpoints()
    for (arm, value, seed), (path, pcfg, tcfg, kind) in specs.items():
        shipped_pcfg, shipped_tcfg = config.SHIPPED[arm].policy, config.SHIPPED[arm].train
        assert pcfg == shipped_pcfg and kind == "gru"
        field = seed_tuning.FIELDS[arm]
        base = shipped_tcfg if field == "action_weight" else config.PAPER_HORIZON.applied(shipped_tcfg)  # beta after alpha
        assert tcfg == replace(base, horizon_steps=seed_tuning.HORIZON_STEPS, seed=seed, **{field: value})
        if field == "action_weight" and value == config.PAPER_HORIZON.applied(shipped_tcfg).action_weight:
            assert path == study[f"{arm}_np250", seed][0]  # the choice: the seed study's N_p = 250 arm
        else:  # a tuning candidate, or a tracked policy of that configuration (Fig. 5's N_p = 250 point)
            assert str(path).startswith((artefacts.TUNING_DIR, artefacts.POLICY_DIR, CHECKPOINTS))
    grids = {"action_weight": sorted(w for w in tuning.ACTION_WEIGHTS if w > 0),
             "motion_weight": sorted(w for w in tuning.MOTION_WEIGHTS if w > 0)}
    for arm, values in seed_tuning.GRID.items():  # the shipped value in the middle, one grid step either side
        field = seed_tuning.FIELDS[arm]
        grid, factor = grids[field], seed_tuning.EDGE_FACTOR[field]
        k = grid.index(getattr(config.SHIPPED[arm].train, field))
        assert values[1:] == tuple(grid[k:k + 2])
        assert values[0] == (grid[k - 1] if k > 0 else pytest.approx(grid[0] / factor, rel=1e-3))
        ordered = sorted(values)  # each extension one factor beyond the ends so far
        for extra in seed_tuning.EDGE_EXTENSIONS[arm]:
            assert extra == pytest.approx(ordered[0] / factor, rel=1e-3) or extra == pytest.approx(ordered[-1] * factor,
                                                                                                   rel=1e-3)
            ordered = sorted(ordered + [extra])
        assert tuple(ordered) == seed_tuning.CANDIDATES[arm]
        assert grid[k + 1] / grid[k] == pytest.approx(factor, rel=0.15)  # the factor is about the grid's step


def test_each_candidate_at_the_shipped_horizon_is_the_shipped_configuration_with_its_field_and_seed_set():
    """At N_p = 100 the grid is the same (the shipped value in the middle); the shipped value's candidates are the
    seed study's N_p = 100 arms, the others tuning candidates."""
    specs = seed_tuning.shipped_checkpoints()
    assert len(specs) == sum(len(a) for a in seed_tuning.SHIPPED_CANDIDATES.values()) * len(seed_tuning.SEEDS)
    study = seeds.checkpoints()
    for (arm, value, seed), (path, pcfg, tcfg, kind) in specs.items():
        shipped_pcfg, shipped_tcfg = config.SHIPPED[arm].policy, config.SHIPPED[arm].train
        field = seed_tuning.FIELDS[arm]
        assert (pcfg, kind) == (shipped_pcfg, "gru")
        assert tcfg == replace(config.SHIPPED_HORIZON.applied(shipped_tcfg), seed=seed, **{field: value})
        assert tcfg.horizon_steps == seed_tuning.SHIPPED_HORIZON_STEPS == config.SHIPPED[arm].train.horizon_steps
        if value == getattr(shipped_tcfg, field):
            assert path == study[arm, seed][0]
        else:
            assert str(path).startswith(artefacts.TUNING_DIR)
    for arm, values in seed_tuning.SHIPPED_CANDIDATES.items():
        assert set(seed_tuning.GRID[arm]) <= set(values)


def test_the_shipped_alphas_and_beta_are_the_stored_choice_at_the_shipped_horizon():
    """config.SHIPPED's alpha per reference base and the position-only policy's beta are what
    figures/seed_tuning.json chose over seeds at N_p = 100, each inside its grid (not at an edge)."""
    stored = json.loads((artefacts.REPO / artefacts.FIGURES / "seed_tuning.json").read_text())
    assert stored["shipped_horizon_steps"] == config.SHIPPED_HORIZON.steps
    assert set(stored["shipped_choice"]) == set(seed_tuning.FIELDS)
    for arm, choice in stored["shipped_choice"].items():
        field = seed_tuning.FIELDS[arm]
        assert getattr(config.SHIPPED[arm].train, field) == pytest.approx(choice["chosen"], rel=1e-3), arm
        assert not choice["at_edge"], arm
    assert config.SHIPPED_HORIZON.unperturbed_action_weight == stored["shipped_choice"]["non_augmented"]["chosen"]
    assert config.SHIPPED_HORIZON.augmented_action_weight == stored["shipped_choice"]["augmented"]["chosen"]


def test_the_paper_horizon_configuration_is_the_stored_choice():
    """config.PAPER_HORIZON (the seed study's N_p = 250 arms) takes the alpha figures/seed_tuning.json chose."""
    stored = json.loads((artefacts.REPO / artefacts.FIGURES / "seed_tuning.json").read_text())
    assert stored["horizon_steps"] == config.PAPER_HORIZON.steps == seed_tuning.HORIZON_STEPS
    for arm, choice in stored["choice"].items():
        if seed_tuning.FIELDS[arm] != "action_weight":
            continue
        assert config.PAPER_HORIZON.applied(config.SHIPPED[arm].train).action_weight == choice["chosen"], arm
        assert config.PAPER_HORIZON.applied(config.SHIPPED[arm].train).horizon_steps == config.PAPER_HORIZON.steps


def _evaluated(errors: dict) -> dict:
    """{arm alpha seed: runs} from {(arm, alpha): [mm per seed]}: two runs per seed, 23 and 58 mm/s."""
    out = {}
    for (arm, alpha), per_seed in errors.items():
        for seed, mm in zip(seed_tuning.SEEDS, per_seed):
            out[f"{arm} {alpha:g} {seed}"] = {"runs": [
                {"trajectory": "square", "speed_mm_s": 23.0, "steps": 300, "position_mm": mm - 1},
                {"trajectory": "square", "speed_mm_s": 38.0, "steps": 200, "position_mm": mm},
                {"trajectory": "square", "speed_mm_s": 58.0, "steps": 100, "position_mm": mm + 5}]}
    return out


def test_the_lowest_seed_mean_wins_and_an_edge_is_flagged():
    a, d = seed_tuning.GRID["augmented"], seed_tuning.GRID["non_augmented"]
    errors = {("augmented", a[0]): [9, 9, 30], ("augmented", a[1]): [10, 11, 12], ("augmented", a[2]): [20, 20, 20],
              ("non_augmented", d[0]): [5, 6, 7], ("non_augmented", d[1]): [8, 8, 8], ("non_augmented", d[2]): [9, 9, 9]}
    choice = seed_tuning.choose(_evaluated(errors), seed_tuning.GRID)
    aug = choice["augmented"]
    assert aug["chosen"] == pytest.approx(a[1]) and not aug["at_edge"]  # one good seed does not choose
    per_seed = [(300 * (mm - 1) + 200 * mm + 100 * (mm + 5)) / 600 for mm in (9, 9, 30)]  # step-weighted
    assert aug["candidates"][f"{a[0]:g}"]["per_seed"] == pytest.approx(per_seed)
    assert aug["candidates"][f"{a[1]:g}"]["per_speed"]["58.0"] == pytest.approx(16.0)
    dr = choice["non_augmented"]
    assert dr["chosen"] == pytest.approx(d[0]) and dr["at_edge"]
    md = seed_tuning.markdown({"tuning_set": ["figure8", "square", "triangle"], "seeds": [0, 1, 2], "choice": choice})
    assert f"| augmented | **alpha {a[1]:g}** |" in md and "a grid edge" in md
    names = {f"{arm} {v:g} {seed}": f"{arm} N_p 100 {v:g} {seed}" for arm, v in errors for seed in seed_tuning.SEEDS}
    shipped = seed_tuning.choose_shipped({names[k]: v for k, v in _evaluated(errors).items()}, seed_tuning.GRID)
    assert {arm: c["chosen"] for arm, c in shipped.items()} == {arm: c["chosen"] for arm, c in choice.items()}
    md = seed_tuning.markdown({"tuning_set": ["figure8"], "seeds": [0, 1, 2], "choice": {}, "shipped_choice": shipped})
    assert "## At the shipped N_p = 100" in md and f"| augmented | **alpha {a[1]:g}** |" in md


def test_a_candidate_counts_as_trained_once_its_checkpoint_holds_all_its_iterations_of_its_configuration():
    path, pcfg, tcfg, _ = seed_tuning.checkpoints()["augmented", 0.001111, 0]  # the seed study's: trained
    assert training.trained(path, tcfg) and training.trained(path, tcfg, pcfg)
    assert not training.trained(path, replace(tcfg, iterations=tcfg.iterations + 1))
    assert not training.trained("data_sample/tuning/policy_none.pt", tcfg)
    # a shipped name whose configuration changed holds the old policy: not this configuration's, to train again
    shipped, spcfg, stcfg, _ = training.entry("measured_ref")
    assert training.trained(shipped, stcfg, spcfg)
    assert not training.trained(shipped, replace(stcfg, horizon_steps=stcfg.horizon_steps + 150))
    assert not training.trained(shipped, stcfg, replace(spcfg, hidden=spcfg.hidden * 2))


def test_the_reference_is_each_arms_n_p_100_configuration_over_the_same_seeds():
    """Beside the candidates, each arm's N_p = 100 configuration (`config.SHIPPED_HORIZON`): a seed study policy."""
    study = {spec[0] for spec in seeds.checkpoints().values()}
    refs = seed_tuning.reference_checkpoints()
    assert set(refs) == {(arm, seed) for arm in seed_tuning.CANDIDATES for seed in seed_tuning.SEEDS}
    for (arm, seed), (path, pcfg, tcfg, kind) in refs.items():
        spcfg, stcfg = config.SHIPPED[arm].policy, config.SHIPPED[arm].train
        assert (pcfg, kind) == (spcfg, "gru") and tcfg == replace(config.SHIPPED_HORIZON.applied(stcfg), seed=seed)
        assert tcfg.horizon_steps == 100 and path in study
    report = {"tuning_set": ["figure8"], "seeds": [0], "choice": {"augmented": {
        "candidates": {"0.001": {"per_seed": [1.0], "mean": 1.0, "per_speed": {"23.0": 1.0, "38.0": 1.0, "58.0": 1.0}}},
        "chosen": 0.001, "at_edge": True, "reference": {"horizon_steps": 100, "alpha": 0.002, "per_seed": [3.0],
                                                        "mean": 3.0, "per_speed": {"23.0": 2.0, "38.0": 3.0, "58.0": 4.0}}}}}
    assert "| augmented, N_p = 100 | alpha 0.002 | 3.00 | 3.00 | 2.00 | 3.00 | 4.00 |" in seed_tuning.markdown(report)


def test_the_stored_record_is_its_runs_chosen_by_the_rule():
    """figures/seed_tuning.json (`tdcr-lite seed-tuning`): its choice and its table regenerate from its stored runs,
    it holds every candidate of the module at the digest its checkpoint is named with, and config's alphas are
    what it chose where the shipped configuration is at its N_p."""
    from tdcr_lite.atomic import read_json

    from tdcr_lite.atomic import STORED_RELATIVE

    stored = read_json(artefacts.path("figures/seed_tuning.json"))
    again = seed_tuning.choose(stored["policies"])  # from the stored (rounded) runs
    for arm, choice in stored["choice"].items():
        assert (choice["chosen"], choice["at_edge"]) == (again[arm]["chosen"], again[arm]["at_edge"]), arm
        for alpha, c in choice["candidates"].items():
            assert c["mean"] == pytest.approx(again[arm]["candidates"][alpha]["mean"], rel=10 * STORED_RELATIVE)
        assert choice["reference"]["mean"] == pytest.approx(again[arm]["reference"]["mean"], rel=10 * STORED_RELATIVE)
    shipped_again = seed_tuning.choose_shipped(stored["policies"])
    for arm, choice in stored["shipped_choice"].items():
        assert (choice["chosen"], choice["at_edge"]) == (shipped_again[arm]["chosen"], shipped_again[arm]["at_edge"])
    assert (artefacts.path("figures/seed_tuning.md")).read_text() == seed_tuning.markdown(stored)
    names = {f"{arm} {alpha:g} {seed}" for arm, alpha, seed in seed_tuning.checkpoints()}
    names |= {seed_tuning.shipped_name(*key) for key in seed_tuning.shipped_checkpoints()}
    assert {seed_tuning.reference_name(arm, seed) for arm, seed in seed_tuning.reference_checkpoints()} <= names
    assert set(stored["policies"]) == names
    for (arm, seed), (path, *_) in seed_tuning.reference_checkpoints().items():  # the digests it was measured with
        from tdcr_lite.policy import load_policy

        assert stored["policies"][seed_tuning.reference_name(arm, seed)]["sha256"] == \
            load_policy(artefacts.path(path))[1]["sha256"]
    assert stored["horizon_steps"] == seed_tuning.HORIZON_STEPS and stored["seeds"] == list(seed_tuning.SEEDS)
    for arm, choice in stored["choice"].items():
        if config.SHIPPED[arm].train.horizon_steps == seed_tuning.HORIZON_STEPS:
            field = seed_tuning.FIELDS[arm]
            assert getattr(config.SHIPPED[arm].train, field) == pytest.approx(choice["chosen"], rel=1e-3), arm


def test_a_tuning_candidate_whose_file_is_not_there_keeps_its_stored_runs(monkeypatch):
    """The tuning folder is not tracked: a candidate there whose file is gone stands as its stored runs; without
    them it is not trained yet; a tracked checkpoint's stored runs never stand for its missing file."""
    _, pcfg, tcfg, kind = training.entry("augmented")
    gone = {("augmented", 0.5, 0): (f"{artefacts.TUNING_DIR}/policy_gone.pt", pcfg, tcfg, kind)}
    monkeypatch.setattr(seed_tuning, "checkpoints", lambda: gone)
    monkeypatch.setattr(seed_tuning, "shipped_checkpoints", lambda: {})
    monkeypatch.setattr(seed_tuning, "shipped_surrogate", lambda: None)
    stored = {"augmented 0.5 0": {"sha256": "x", "runs": []}}
    assert seed_tuning.evaluate(dict(stored)) == stored
    with pytest.raises(FileNotFoundError, match="policy_gone.pt: not trained yet"):
        seed_tuning.evaluate({})
    tracked = {("augmented", 0.5, 0): (f"{CHECKPOINTS}/policy_gone.pt", pcfg, tcfg, kind)}
    monkeypatch.setattr(seed_tuning, "checkpoints", lambda: tracked)
    with pytest.raises(FileNotFoundError, match="policy_gone.pt: not trained yet"):
        seed_tuning.evaluate(dict(stored))
