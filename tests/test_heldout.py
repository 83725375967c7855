"""The held-out test family: its shapes, the stored placement and its rules, the file's checks, the stage's table."""
import json

import numpy as np
import pytest

from tdcr_lite import data, reference_files, test_paths
from tdcr_lite.paper import artefacts
from studies import heldout
from tdcr_lite.trajectories import SPEEDS_MM_S


def test_the_shapes_are_glyphs_polygons_spirals_and_strokes_in_the_letters_box():
    shapes = test_paths.shapes()
    assert len(shapes) >= 20 and len(set(shapes)) == len(shapes)
    kinds = {k: sum(n.startswith(k) for n in shapes) for k in ("spiral", "stroke")}
    assert kinds == {"spiral": 3, "stroke": 6} and set(test_paths.GLYPHS) <= set(shapes)
    for name, points in shapes.items():
        span = np.ptp(points, 0)
        assert (span <= np.asarray(test_paths.BOX_MM) + 1e-9).all() and span.max() > 50, name
        assert np.allclose((points.min(0) + points.max(0)) / 2, 0.0), name


@pytest.fixture(scope="module")
def family():
    return heldout.load_family()


def test_the_stored_family_is_each_shape_moved_and_its_starts_span_the_letters_and_beyond(family):
    shapes = test_paths.shapes()
    assert [p.name for p in family] == list(shapes)
    for p in family:
        offset = p.plane_mm - shapes[p.name]  # a placement only moves the shape
        assert np.allclose(offset, offset[0], atol=1e-5), p.name
        assert p.start_distance_mm == pytest.approx(np.linalg.norm(p.plane_mm[0]), abs=1e-5)
        assert np.linalg.norm(p.plane_mm, axis=1).max() <= test_paths.REACH_LIMIT_MM + 1e-5
    starts = [p.start_distance_mm for p in family]
    letters = test_paths.letters_start_distances_mm()
    assert min(starts) <= min(letters) and max(starts) >= max(letters)


def test_no_stored_path_runs_along_a_letter_or_copies_a_data_path(family):
    dataset = data.load(artefacts.path(artefacts.DATASET))
    excluded = [test_paths.letter_points(n, 1.0) for n in test_paths.EXCLUDED_PATHS]
    sessions = test_paths.session_paths(dataset)
    for p in family:
        points = test_paths.to_3d(test_paths.resample(p.plane_mm, 1.0), test_paths.RobotParams(), p.depth_mm)
        assert test_paths.clear(points, excluded, sessions), p.name


def test_stored_paths_are_reachable_and_run_at_their_speed(family):
    """The letters' reachability check on a glyph with corners and a spiral (all 21 take minutes;
    `test_paths.family` checked each when it placed them), and one step of the speed per 20 ms."""
    chosen = [p for p in family if p.name in ("M", "spiral_out_2")]
    refs = test_paths.references(chosen, [SPEEDS_MM_S[-1]])
    reference_files.check_references([r.poses for r in refs], names=[r.name for r in refs])
    for r in test_paths.references(chosen[:1], SPEEDS_MM_S):
        steps = np.linalg.norm(np.diff(r.poses[:, :3], axis=0), axis=1)
        assert np.median(steps) == pytest.approx(r.speed_mm_s * 0.02, rel=0.03)


def test_a_bad_family_file_is_refused_with_its_name(tmp_path):
    with pytest.raises(FileNotFoundError, match="heldout --place"):
        heldout.load_family(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json: not a readable test family"):
        heldout.load_family(bad)
    record = json.loads(artefacts.path(heldout.FAMILY_FILE).read_text())
    record["paths"][3]["plane_mm"] = [[0.0, 1.0]]
    bad.write_text(json.dumps(record))
    with pytest.raises(ValueError, match=r"paths\[3\].plane_mm"):
        heldout.load_family(bad)
    record["format"] = "other"
    bad.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="expected a 'tdcr_lite.test_family' record"):
        heldout.load_family(bad)


def test_the_ratios_and_the_table_come_from_the_rows():
    def row(mm):
        return {k: {"position_mm": mm[i], "orientation_deg": 1.0} for i, k in enumerate(("23.0", "38.0", "58.0",
                                                                                         "average"))}
    rows = {"augmented": {"family": row([10, 12, 14, 12]), "letters": row([5, 6, 7, 6])},
            "non_augmented": {"family": row([20, 24, 28, 24]), "letters": row([10, 6, 7, 8])},
            "jacobian_hybrid": {"family": row([8, 24, 7, 16]), "letters": None}}
    r = heldout.ratios(rows, ["23.0", "38.0", "58.0"])
    assert r["family"]["average"]["augmented_over_dataset_ref"] == pytest.approx(0.5)
    assert r["family"]["23.0"]["augmented_over_best_jacobian"] == pytest.approx(10 / 8)
    assert r["family"]["38.0"]["augmented_over_best_jacobian"] == pytest.approx(12 / 24)
    assert "letters" in r and r["letters"]["38.0"]["augmented_over_dataset_ref"] == pytest.approx(1.0)
    md = heldout.markdown({"speeds_mm_s": [23.0, 38.0, 58.0], "paths": [{}] * 21, "family_file": "f.json",
                           "rows": rows, "ratios": r})
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert all(line.count("|") == table[0].count("|") for line in table)  # every row as wide as the header
    assert "| jacobian_hybrid | 8.00 | - |" in md


@pytest.mark.regenerates
def test_a_stored_family_run_regenerates(family):
    """The augmented policy and the position-tuned hybrid Jacobian on the shortest run of the family (its fastest
    speed), as `tdcr-lite heldout` stored them: the family file, the checkpoints and the numbers belong together."""
    from tdcr_lite.atomic import STORED_RELATIVE
    from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, track
    from tdcr_lite.paper import table1
    from tdcr_lite.atomic import read_json

    stored = read_json(artefacts.path("figures/heldout.json"))
    length = {p.name: np.linalg.norm(np.diff(p.plane_mm, axis=0), axis=1).sum() for p in family}
    shortest = test_paths.references([min(family, key=lambda p: length[p.name])], [SPEEDS_MM_S[-1]])[0]
    ctrls = table1.controllers(read_json(artefacts.path(artefacts.JACOBIAN_SWEEP)), names=["augmented"],
                               jacobian_modes=["hybrid"])
    for name in ("augmented", "jacobian_hybrid_position"):
        run = next(r for r in stored["runs"][name] if r["trajectory"] == shortest.name
                   and r["speed_mm_s"] == shortest.speed_mm_s)
        live = track(ctrls[name], shortest)
        assert live.position_mm == pytest.approx(run["position_mm"], rel=STORED_RELATIVE, abs=REPEAT_TOLERANCE_MM)


def test_reuse_keeps_the_runs_of_unchanged_controllers_and_reruns_the_changed_ones(tmp_path, monkeypatch):
    """`heldout.stage(reuse=True)` evaluates only the controllers whose settings (or checkpoint) changed."""
    from types import SimpleNamespace

    from tdcr_lite.atomic import write_json
    from tdcr_lite.jacobian import JacobianConfig, JacobianController, SpeedScheduledJacobian
    from studies import heldout

    settings = {"jacobian_hybrid": JacobianController(JacobianConfig(gain_per_s=5.0)),
                "jacobian_per_speed": SpeedScheduledJacobian({v: JacobianConfig(gain_per_s=v / 10) for v in SPEEDS_MM_S})}
    evaluated = []

    def fake_evaluate(ctrls, references):
        evaluated.append(sorted(ctrls))
        run = SimpleNamespace(name="p", speed_mm_s=23.0, steps=10, position_mm=1.0, reach_position_mm=2.0)
        summary = {k: {"position_mm": 1.0, "orientation_deg": 1.0} for k in [*map(float, SPEEDS_MM_S), "average"]}
        return {n: {"results": [run], "summary": summary} for n in ctrls}

    monkeypatch.setattr(heldout, "controllers", lambda sweep, names=None: dict(settings))
    monkeypatch.setattr(heldout, "evaluate", fake_evaluate)
    monkeypatch.setattr(heldout.test_paths, "references", lambda family: [])
    write_json(tmp_path / "table1.json", {"rows": {}})
    heldout.stage(tmp_path, reuse=True)
    heldout.stage(tmp_path, reuse=True)
    settings["jacobian_hybrid"] = JacobianController(JacobianConfig(gain_per_s=10.0))
    heldout.stage(tmp_path, reuse=True)
    heldout.stage(tmp_path, reuse=False)
    assert evaluated == [["jacobian_hybrid", "jacobian_per_speed"], [], ["jacobian_hybrid"],
                         ["jacobian_hybrid", "jacobian_per_speed"]]
    policy = heldout.identity("augmented", None)
    assert set(policy) == {"sha256"} and len(policy["sha256"]) == 64
