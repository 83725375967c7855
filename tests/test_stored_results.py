"""The stored figure data (figures/*.json, written by `tdcr-lite reproduce`) regenerate from the shipped inputs."""
import json
from pathlib import Path

import pytest

from tdcr_lite import surrogate, trajectories
from tdcr_lite.augmentation import AugmentationConfig
from tdcr_lite.atomic import STORED_RELATIVE
from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, track, track_on_surrogate
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.paper import config, sweeps
from tdcr_lite.paper.tuning import jacobian_config
from tdcr_lite.deployment import load_controller

ROOT = Path(__file__).resolve().parents[1]
FIG = ROOT / "figures"


def repeats(stored):
    """A live number equals a stored one: to the measured cross-CPU spread and the stored number's rounding."""
    return pytest.approx(stored, rel=STORED_RELATIVE, abs=REPEAT_TOLERANCE_MM)


@pytest.fixture(scope="module")
def model():
    return surrogate.load(ROOT / "data_sample" / "surrogate_tiny.pt")[0]


def _stored_run(table, name, trajectory, speed):
    return next(r for r in table["runs"][name] if r["trajectory"] == trajectory and r["speed_mm_s"] == speed)


@pytest.mark.regenerates
def test_table1_runs_regenerate(model):
    table = json.loads((FIG / "table1.json").read_text())
    ref = trajectories.letter("line", 58.0)
    best = table["jacobian_sweep_best"]["hybrid"]
    runs = {"augmented": load_controller(ROOT / config.SHIPPED["augmented"][0], model),
            "jacobian_hybrid": JacobianController(jacobian_config(best))}
    for name, ctrl in runs.items():
        again = track(ctrl, ref)
        stored = _stored_run(table, name, "line", 58.0)
        assert again.position_mm == repeats(stored["position_mm"]), name
        assert again.orientation_deg == repeats(stored["orientation_deg"]), name


@pytest.mark.regenerates
def test_sweep_point_and_fit_regenerate(model):
    sweep = json.loads((FIG / "sweeps.json").read_text())
    name = "augmented"
    ctrl = load_controller(ROOT / config.SHIPPED[name][0], model)
    k = sweep["evaluated"][name]["trajectories"].index("line@38")
    ref = trajectories.letter("line", 38.0)
    assert track(ctrl, ref).position_mm == repeats(sweep["evaluated"][name]["robot_mm"][k])
    assert track_on_surrogate(ctrl, ref, model).position_mm == repeats(sweep["evaluated"][name]["surrogate_mm"][k])
    fit = sweeps.correlation(sweep["evaluated"])
    assert fit["pearson_r"] == pytest.approx(sweep["fig3"]["pearson_r"], rel=10 * STORED_RELATIVE)  # from rounded points


def test_results_json_agrees_with_the_tables():
    results = json.loads((FIG / "results.json").read_text())
    table = json.loads((FIG / "table1.json").read_text())
    assert results["table1"]["rows"] == table["rows"]
    assert results["seeds"]["dataset"] == 0 and results["command"].startswith("tdcr-lite reproduce")
    assert results["setpoint_hold"] == json.loads((FIG / "setpoint_hold.json").read_text())["rows"]
    assert results["start"] == json.loads((FIG / "start.json").read_text())["controllers"]
    ablation = json.loads((FIG / "ablation.json").read_text())
    assert results["ablation"]["rows"] == ablation["rows"]
    for name in ("augmented", "non_augmented"):  # the ablation's Table I rows are Table I's runs
        assert ablation["rows"][name]["summary"] == table["rows"][name]
    for png in ("fig1_robot.png", "fig1_pipeline.png", "fig2_tracking.png", "fig3_surrogate_vs_robot.png",
                "fig4_lookahead.png", "fig5_horizon.png", "setpoint_hold.png", "start.png", "ablation.png"):
        assert (FIG / png).stat().st_size > 5_000, png


@pytest.mark.parametrize("report, field, shipped", [
    ("action_weight_tuning.json", "action_weight", lambda: config.SHIPPED["augmented"][2].action_weight),
    ("dataset_ref_action_weight_tuning.json", "action_weight", lambda: config.SHIPPED["non_augmented"][2].action_weight),
    ("horizon_tuning.json", "horizon_steps", lambda: config.SHIPPED["augmented"][2].horizon_steps),
    ("motion_weight_tuning.json", "motion_weight", lambda: config.SHIPPED["position_only"][2].motion_weight),
    ("orientation_amplitude_tuning.json", "orientation_amplitude_rad",
     lambda: config.SHIPPED["augmented"][2].augmentation.bias_rad),
    ("position_scale_tuning.json", "position_scale",
     lambda: config.SHIPPED["augmented"][2].augmentation.bias_mm / AugmentationConfig().bias_mm),
    ("mask_probability_tuning.json", "mask_probability",
     lambda: config.SHIPPED["augmented"][2].augmentation.mask_probability),
])
def test_shipped_configuration_is_what_the_documented_tuning_chose(report, field, shipped):
    stored = json.loads((FIG / report).read_text())
    rows = [r for r in stored["rows"] if r[field] in stored.get("eligible", [r[field]])]  # the values it may choose
    best = min(rows, key=lambda r: r["average"]["position_mm"])
    assert stored[f"best_{field}"] == best[field] == shipped()
    assert stored["tuning_trajectory"] == "figure8"  # never a test letter


@pytest.mark.parametrize("status, suffix", [("", ""), (" M tdcr_lite/robot.py", ".dirty")])
def test_code_version_names_the_commit_and_flags_changed_package_files(monkeypatch, status, suffix):
    import subprocess
    from types import SimpleNamespace

    from tdcr_lite import __version__
    from tdcr_lite.paper import run_record

    def fake_run(cmd, **kwargs):
        return SimpleNamespace(stdout="abc1234\n" if "rev-parse" in cmd else status)

    monkeypatch.setattr(subprocess, "run", fake_run)
    assert run_record.code_version() == f"{__version__}+abc1234{suffix}"
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: (_ for _ in ()).throw(OSError("no git")))
    assert run_record.code_version() == __version__


def stored_best_feedback() -> dict:
    """The swept feedback-only row the setpoint hold's gains run at (its damping and rotation weight)."""
    return json.loads((FIG / "table1.json").read_text())["jacobian_sweep_best"]["feedback"]


@pytest.mark.regenerates
def test_setpoint_hold_rows_regenerate(model):
    """figures/setpoint_hold.json: the oscillating Jacobian row and the augmented policy's row, repeated live."""
    from tdcr_lite.paper.setpoint import setpoint_hold

    stored = json.loads((FIG / "setpoint_hold.json").read_text())
    reference = trajectories.setpoint_step()
    assert stored["reference"] == reference.name
    jac = next(r for r in stored["rows"] if r["mode"] == "feedback" and r["gain_per_s"] == 20.0)
    runs = {"augmented": (load_controller(ROOT / config.SHIPPED["augmented"][0], model),
                          next(r for r in stored["rows"] if r["mode"] == "augmented")),
            "feedback K=20": (JacobianController(JacobianConfig("feedback", 20.0, jac["damping"], rotation_weight_mm_per_rad=(
                jacobian_config(stored_best_feedback()).rotation_weight_mm_per_rad))), jac)}
    for name, (ctrl, row) in runs.items():
        again = setpoint_hold(ctrl, reference)
        for key in ("tail_peak_to_peak_mm", "tail_speed_rms_mm_s", "tail_error_mm"):
            assert again[key] == repeats(row[key]), (name, key)


TIMING_KEYS = ("seconds", "regenerate_s", "code_version", "evaluation_seconds", "finished")


def _keys(x, path=""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield f"{path}/{k}", k
            yield from _keys(v, f"{path}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _keys(v, f"{path}[{i}]")


def test_the_figures_hold_no_timing_or_code_version():
    """What reproduce writes into figures/ does not depend on when or how fast it ran (that goes to the untracked
    run record), so rerunning it on an unchanged checkout leaves git status clean. Training records keep the
    time a checkpoint took to train: a property of the checkpoint, read from it."""
    for path in sorted(Path("figures").glob("*.json")):
        if path.name.startswith("oracle") or path.name == "surrogate_mpc.json":
            continue  # written by `tdcr-lite oracle`, not by reproduce: the planners report their own cost
        for where, key in _keys(json.loads(path.read_text())):
            if key in TIMING_KEYS and "/training/" not in where:
                raise AssertionError(f"{path}: {where} is a timing or code version")


@pytest.mark.regenerates
def test_two_runs_of_the_cheap_stages_write_byte_identical_files(tmp_path):
    from tdcr_lite.paper import calibration_stage

    for run in ("a", "b"):
        calibration_stage.stage(tmp_path / run)
        calibration_stage.fig1(tmp_path / run)
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert len(files) >= 8 and files == sorted(p.name for p in (tmp_path / "b").iterdir())
    for name in files:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_the_written_out_configuration_is_the_one_table_i_was_made_with():
    from dataclasses import asdict

    stored = json.loads(Path("figures/table1.json").read_text())["policy_configs"]
    from tdcr_lite.atomic import rounded

    assert stored == rounded({n: {"policy": asdict(p), "train": asdict(t)} for n, (_, p, t) in config.SHIPPED.items()})
    for name, (path, pcfg, tcfg) in config.SHIPPED.items():  # and the checkpoints were trained with it
        from tdcr_lite.policy import load_policy

        from tdcr_lite.train_policy import PolicyTrainConfig

        trained = load_policy(config.path(path))[1]["meta"]["configs"]["train"]
        written = json.loads(json.dumps(asdict(tcfg)))
        # a field added after a checkpoint was trained is absent from its record and must be at its default
        assert {k: written[k] for k in trained} == trained, name
        assert all(written[k] == getattr(PolicyTrainConfig(), k) for k in set(written) - set(trained)), name


def test_the_stored_floor_is_consistent_with_table_i():
    """figures/oracle.json (`tdcr-lite oracle`): each controller's multiple of the floor is its Table I error over
    the oracle's, speed by speed, and the floor is below every controller."""
    oracle = json.loads(Path("figures/oracle.json").read_text())
    rows = json.loads(Path("figures/table1.json").read_text())["rows"]
    floor = oracle["runs"]["chosen"]["summary"]
    assert set(oracle["multiples_of_the_floor"]) == set(rows)
    for name, multiples in oracle["multiples_of_the_floor"].items():
        for key, m in multiples.items():
            assert m == pytest.approx(rows[name][key]["position_mm"] / floor[key]["position_mm"], rel=3 * STORED_RELATIVE)
            assert m > 1.0, (name, key)
    assert oracle["runs"]["chosen"]["planning_robot_steps_per_control_step"] == 32 * 50


def test_the_stored_surrogate_mpc_was_chosen_on_the_figure_eight_and_stays_above_the_floor():
    """figures/surrogate_mpc.json (`tdcr-lite oracle`): the settings run on the 15 pairs are the tuning's lowest
    on the figure eight, and planning through the learned model does not reach the oracle's floor."""
    stored = json.loads((FIG / "surrogate_mpc.json").read_text())
    tuning = stored["tuning"]
    assert tuning["tuning_trajectory"] == "figure8"
    best = min(tuning["rows"], key=lambda n: tuning["rows"][n]["summary"]["average"]["position_mm"])
    assert tuning["best"] == best and stored["chosen"]["config"] == tuning["rows"][best]["config"]
    floor = json.loads((FIG / "oracle.json").read_text())["runs"]["chosen"]["summary"]
    mpc = stored["chosen"]["summary"]
    assert all(mpc[k]["position_mm"] > floor[k]["position_mm"] for k in floor)
    assert len(stored["chosen"]["runs"]) == 15


@pytest.mark.regenerates
def test_an_ablation_run_and_the_start_regenerate():
    """A stored ablation run (the policy trained through the memoryless surrogate, deployed with it) repeats live,
    and the stored start protocol is the evaluation's."""
    from tdcr_lite.evaluation import HOLD_S
    from tdcr_lite.paper.training import shipped_controller

    ablation = json.loads((FIG / "ablation.json").read_text())
    assert set(ablation["rows"]) == set(config.ABLATION) | {"augmented", "non_augmented", "measured_ref",
                                                             "augmented_relative"}
    row = ablation["rows"]["augmented_memoryless"]
    assert row["surrogate"] == "mlp"
    stored = next(r for r in row["runs"] if r["trajectory"] == "line" and r["speed_mm_s"] == 58.0)
    again = track(shipped_controller("augmented_memoryless"), trajectories.letter("line", 58.0))
    assert again.position_mm == repeats(stored["position_mm"])
    start = json.loads((FIG / "start.json").read_text())
    assert start["hold_s"] == HOLD_S
    assert {"augmented", "non_augmented", "jacobian_hybrid"} <= set(start["controllers"])


def test_the_claims_table_is_computed_from_the_stored_results():
    from tdcr_lite.paper import claims

    results = json.loads((FIG / "results.json").read_text())
    rows = claims.claims(results, json.loads((FIG / "oracle.json").read_text()), json.loads((FIG / "sweeps.json").read_text()))
    first = rows[0]
    ratios = [results["table1"]["checks"][k]["position_ratio_to_non_augmented"] for k in claims.SPEEDS]
    assert first["here"] == " / ".join(f"{r:.2f}" for r in ratios)
    assert first["verdict"] == ("at the shipped seed" if max(ratios) <= 0.7 else "not at every speed")  # one draw
    assert claims.markdown(rows).count("\n") == len(rows) + 2
    assert all(r["why"] for r in rows)
    fig4 = next(r for r in rows if r["claim"].startswith("Fig. 4"))
    n_r = [results["fig4_n_r_mm"][k] for k in sorted(results["fig4_n_r_mm"], key=float)]
    assert fig4["verdict"] == ("reproduced" if all(b <= a + 1.0 for a, b in zip(n_r, n_r[1:])) else "not on the robot")


def test_a_claim_s_verdict_and_why_follow_the_numbers():
    from tdcr_lite.paper import claims

    results = json.loads((FIG / "results.json").read_text())
    results["fig4_n_r_mm"] = {"1": 30.0, "10": 20.0, "50": 10.0, "75": 10.5}
    results["ablation"] = {"rows": {}, "augmented_over_dataset_ref_all_seed_pairs": {"average": [0.4, 0.6]}}
    rows = {r["claim"][:6]: r for r in claims.claims(results)}
    assert rows["Fig. 4"]["verdict"] == "reproduced" and "single-seed" in rows["Fig. 4"]["why"]
    assert "0.40 to 0.60" in rows["augmen"]["why"]
    assert "not run" in rows["the au"]["why"]  # the Jacobian row without the floor


def test_every_stored_tuning_record_chose_the_shipped_value():
    """tuning.shipped_choices (what notebook 05's appendix prints) names a record for every choice, and each
    record's choice is the shipped value."""
    from tdcr_lite.paper import tuning

    for stem, (field, shipped) in tuning.shipped_choices().items():
        assert json.loads((FIG / f"{stem}_tuning.json").read_text())[f"best_{field}"] == shipped, stem
