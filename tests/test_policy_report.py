"""Table I and Fig. 2 helpers on tiny, hand-made inputs (headless)."""
import dataclasses

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

from tdcr_lite import trajectories
from tdcr_lite.paper import artefacts, table1
from tdcr_lite.paper.training import entry
from studies import tuning
from tdcr_lite.augmentation import AugmentationConfig
from tdcr_lite.evaluation import TrackingResult, summarise


def _run(name, speed, pos, rot, steps=10):
    tip = np.tile(trajectories.drawing_plane()[0], (steps, 1))
    return TrackingResult(name, speed, steps, pos, rot, 0.1, tip, np.zeros((steps, 9)))


def _evaluated(errors):
    """errors: {controller: (pos at each speed, rot)} -> the shape `table1.evaluate` returns."""
    out = {}
    for name, (pos, rot) in errors.items():
        results = [_run(letter, v, p, rot) for v, p in zip(trajectories.SPEEDS_MM_S, pos) for letter in ("O", "line")]
        out[name] = {"results": results, "summary": summarise(results), "seconds": 1.0}
    return out


@pytest.fixture
def evaluated():
    return _evaluated({"augmented": ((5, 6, 7), 1.0), "non_augmented": ((10, 10, 10), 2.0),
                       "position_only": ((4, 6, 8), 3.0), "jacobian_hybrid": ((20, 30, 14), 5.0),
                       "jacobian_feedback": ((25, 12, 40), 4.0)})


def test_table_ratios_and_checks(evaluated):
    tab = table1.table(evaluated)
    c23, c38, c58 = (tab["checks"][str(v)] for v in trajectories.SPEEDS_MM_S)
    assert c23["best_jacobian"] == "jacobian_hybrid" and c23["position_ratio_to_best_jacobian"] == pytest.approx(0.25)
    assert c38["best_jacobian"] == "jacobian_feedback" and c38["position_ratio_to_best_jacobian"] == pytest.approx(0.5)
    assert c58["position_ratio_to_best_jacobian"] == pytest.approx(0.5)
    assert c38["position_ratio_to_non_augmented"] == pytest.approx(0.6)
    assert c23["position_only_not_worse"] and c38["position_only_not_worse"] and not c58["position_only_not_worse"]
    assert all(c["orientation_below_jacobian"] for c in tab["checks"].values())
    assert tab["rows"]["augmented"]["average"]["position_mm"] == pytest.approx(6.0)
    assert len(tab["runs"]["augmented"]) == 6


def test_markdown_has_every_row_and_the_paper(evaluated):
    md = table1.markdown(table1.table(evaluated))
    for name in evaluated:
        assert table1.ROW_LABELS[name] in md
    assert "24.46" in md and "14.25" in md  # the paper's hybrid Jacobian and augmented rows
    assert "| 0.25 (jacobian_hybrid) |" in md


def test_fig2_draws_each_test_trajectory_at_one_speed(evaluated):
    refs = [trajectories.Reference(n, 38.0, np.zeros((5, 6)) + [*trajectories.drawing_plane()[0], 0, 0, 0],
                                   np.zeros((5, 6))) for n in ("O", "line")]
    fig = table1.fig2(evaluated, refs)
    assert len(fig.axes) == 2 and [a.get_title() for a in fig.axes] == ["O at 38 mm/s", "line at 38 mm/s"]
    assert len(fig.axes[0].lines) == 3  # reference, augmented policy, hybrid Jacobian


def test_plane_coordinates_of_the_drawing_axes():
    origin, u, w = trajectories.drawing_plane()
    xy = table1.plane_coordinates(np.stack([origin, origin + 3 * u, origin - 2 * w]))
    assert np.allclose(xy, [[0, 0], [3, 0], [0, -2]])


def test_tune_trains_each_candidate_measures_it_and_keeps_the_lowest(tmp_path):
    """The tuning helper on two tiny candidates: every row measured on the tuning trajectory, the best the min,
    a second call resumes the finished runs and reports the same numbers, and a finished checkpoint without its
    resumable state (as every shipped one is) is measured, never trained again over itself."""
    import json

    from tdcr_lite.policy import PolicyConfig
    from tdcr_lite.train_policy import PolicyTrainConfig

    base = PolicyTrainConfig(iterations=2, batch_size=4, warmup_steps=10, horizon_steps=10, val_every=1,
                             val_windows=4, checkpoint_every=1)
    candidates = {w: (tmp_path / f"p{w}.pt", PolicyConfig(lookahead=5), dataclasses.replace(base, action_weight=w))
                  for w in (1.0, 0.1)}
    report = tuning._tune("action_weight", candidates, "t.json", artefacts.path(artefacts.DATASET),
                                 tmp_path, progress=False)
    rows = report["rows"]
    assert [r["action_weight"] for r in rows] == [1.0, 0.1]
    for r in rows:
        assert set(r) >= {"23.0", "38.0", "58.0", "average"} and r["average"]["position_mm"] > 0
    best = min(rows, key=lambda r: r["average"]["position_mm"])
    assert report["best_action_weight"] == best["action_weight"]
    from tdcr_lite.atomic import rounded

    stored = rounded(json.loads(json.dumps(rows)))
    assert json.loads((tmp_path / "t.json").read_text())["rows"] == stored
    assert all(len(r["sha256"]) == 64 for r in rows)
    again = tuning._tune("action_weight", candidates, "t.json", artefacts.path(artefacts.DATASET),
                                tmp_path, progress=False)
    assert again["rows"] == stored  # the stored rows of unchanged checkpoints, kept
    edited = json.loads((tmp_path / "t.json").read_text())
    edited["rows"][0].update(sha256="0" * 64, average={"position_mm": 0.0, "orientation_deg": 0.0})
    (tmp_path / "t.json").write_text(json.dumps(edited))
    assert tuning._tune("action_weight", candidates, "t.json", artefacts.path(artefacts.DATASET), tmp_path,
                        progress=False)["rows"][0] == rows[0]  # another digest: measured again
    rows = json.loads((tmp_path / "t.json").read_text())["rows"]
    for last in tmp_path.glob("*.last.pt"):
        last.unlink()  # as a shipped checkpoint is: finished, with no resumable state beside it
    finished = {p: p.read_bytes() for p in tmp_path.glob("p*.pt")}
    third = tuning._tune("action_weight", candidates, "t.json", artefacts.path(artefacts.DATASET),
                         tmp_path, progress=False)
    assert third["rows"] == rows and not list(tmp_path.glob("*.last.pt"))  # measured, not trained again
    assert {p: p.read_bytes() for p in finished} == finished
    worst = max(rows, key=lambda r: r["average"]["position_mm"])["action_weight"]

    def only_the_worst(w):
        """a rule that leaves one value"""
        return w == worst

    ruled = tuning._tune("action_weight", candidates, "t.json", artefacts.path(artefacts.DATASET), tmp_path,
                         progress=False, eligible=only_the_worst)
    assert ruled["best_action_weight"] == worst and ruled["eligible"] == [worst]
    assert ruled["eligible_rule"] == "a rule that leaves one value"
    assert not tuning.alpha_is_positive(0.0) and tuning.alpha_is_positive(1e-6)


def _tuning_candidates(monkeypatch, tune) -> dict:
    """{value: (checkpoint, policy config, training config)} that a tuning function would train."""
    seen = {}
    monkeypatch.setattr(tuning, "_tune", lambda field, configs, *a, **k: seen.update(configs))
    tune()
    return seen


STEPS = {  # tuning step -> (the shipped policy it varies, the value it varies, its candidates)
    "alpha": ("augmented", lambda c: c.action_weight, tuning.ACTION_WEIGHTS),
    "alpha_dataset_ref": ("non_augmented", lambda c: c.action_weight, tuning.ACTION_WEIGHTS),
    "horizon": ("augmented", lambda c: c.horizon_steps, tuning.HORIZONS),
    "motion": ("position_only", lambda c: c.motion_weight, tuning.MOTION_WEIGHTS),
    "orientation": ("augmented", lambda c: c.augmentation.bias_rad, tuning.ORIENTATION_AMPLITUDES_RAD),
    "position": ("augmented", lambda c: c.augmentation.bias_mm / AugmentationConfig().bias_mm, tuning.POSITION_SCALES),
    "mask": ("augmented", lambda c: c.augmentation.mask_probability, tuning.MASK_PROBABILITIES),
}


@pytest.mark.parametrize("step", sorted(STEPS))
def test_each_tuning_step_varies_one_value_of_a_shipped_policy_and_names_its_runs_by_content(monkeypatch, step):
    """Every candidate is the shipped configuration with the step's value changed (and nothing else: putting the
    shipped value back gives the shipped configuration); the candidate at the shipped value is the shipped
    checkpoint itself; the others are named by the registry in the tuning folder."""
    from tdcr_lite.paper import registry

    base, value_of, values = STEPS[step]
    shipped_path, shipped_p, shipped_t, _ = entry(base)
    got = _tuning_candidates(monkeypatch, tuning.TUNINGS[step])
    assert list(got) == list(values)
    _, shipped_value = tuning.shipped_choices()[tuning.RECORDS[step]]
    assert value_of(shipped_t) == pytest.approx(shipped_value)
    for v, (path, pcfg, tcfg) in got.items():
        assert pcfg == shipped_p and value_of(tcfg) == pytest.approx(v)
        if v == shipped_value:
            assert (path, tcfg) == (shipped_path, shipped_t)
        else:
            assert tcfg != shipped_t and path == registry.checkpoint(pcfg, tcfg, "gru", artefacts.TUNING_DIR)
    if step in ("orientation", "position"):  # the amplitudes move together, three at a time
        for v, (_, _, tcfg) in got.items():
            aug, paper = tcfg.augmentation, AugmentationConfig()
            if step == "orientation":
                assert (aug.bias_rad, aug.sine_amplitude_rad, aug.step_rad) == (v, v, v)
            else:
                assert (aug.bias_mm, aug.sine_amplitude_mm, aug.step_mm) == pytest.approx(
                    (v * paper.bias_mm, v * paper.sine_amplitude_mm, v * paper.step_mm))


def test_a_tuning_candidate_that_is_a_sweep_policy_is_that_checkpoint(monkeypatch):
    """The horizon step's N_p = 250 is the Fig. 5 sweep's point at 250: one file, trained once."""
    from tdcr_lite.paper import sweeps

    horizons = _tuning_candidates(monkeypatch, tuning.tune_horizon)
    assert horizons[250][0] == sweeps.sweep_configs()["np250"][0]


def test_tuning_lines_give_each_candidate_its_value_and_errors():
    row = lambda v, mm: {"motion_weight": v, "23.0": {"position_mm": mm}, "58.0": {"position_mm": mm + 2},
                         "average": {"position_mm": mm + 1, "orientation_deg": 1.5}}
    report = {"rows": [row(0.0, 30.0), row(1e-3, 10.0)], "best_motion_weight": 1e-3,
              "speeds_mm_s": [23.0, 58.0]}
    from tdcr_lite.paper.doc_tables import TUNING_RECORDS, tuning_lines

    lines = tuning_lines(report)
    assert len(lines) == 2 and lines[1].startswith("motion_weight   0.001: figure eight  11.00 mm,  1.50 deg")
    assert lines[0].endswith("(23 / 58 mm/s: 30.0 / 32.0)")
    assert TUNING_RECORDS == tuple(tuning.shipped_choices())  # the order notebook 05 prints the records in


def test_markdown_shows_the_stored_floor_under_the_controllers(evaluated):
    floor = {k: {"position_mm": 1.5, "orientation_deg": 0.5} for k in ("23.0", "38.0", "58.0", "average")}
    md = table1.markdown(table1.table(evaluated), floor)
    lines = md.splitlines()
    row = next(i for i, line in enumerate(lines) if line.startswith(f"| {table1.FLOOR_LABEL}"))
    assert "| 1.50 | 0.5 |" in lines[row] and row < lines.index("The paper's Table I (real robot):")
    assert table1.FLOOR_LABEL not in table1.markdown(table1.table(evaluated))
    mpc = {k: {"position_mm": 7.25, "orientation_deg": 2.5} for k in floor}
    lines = table1.markdown(table1.table(evaluated), floor, mpc).splitlines()
    mpc_row = next(i for i, line in enumerate(lines) if line.startswith(f"| {table1.SURROGATE_MPC_LABEL}"))
    assert "| 7.25 | 2.5 |" in lines[mpc_row] and mpc_row < lines.index("The paper's Table I (real robot):")
