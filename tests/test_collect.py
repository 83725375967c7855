"""Data collection: closed-loop tracking of named paths, with the commanded reference logged beside every step."""
import numpy as np
import pytest
import torch

from tdcr_lite import collect as col
from tdcr_lite import data
from tdcr_lite.collect import CollectionConfig
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.robot import RobotParams
from tdcr_lite.trajectories import LETTERS, letter

CFG = CollectionConfig(n_sessions=3, duration_s=8.0, seed=7)


@pytest.fixture(scope="module")
def collected():
    return col.collect(CFG)


def test_the_logged_reference_is_the_one_the_collecting_controller_tracked(collected):
    """Recompute every command from the logged observations and references, with the session's drawn gains and
    perturbations: a log whose reference were shifted by one step, or were the measured pose, would not match."""
    arrays, params = collected["arrays"], RobotParams()
    plans = col.session_plans(CFG, params)
    n = int(round(CFG.duration_s / params.dt_s))
    obs, action, ref = (torch.as_tensor(arrays[k].reshape(CFG.n_sessions, n, -1), dtype=torch.float64)
                        for k in ("obs", "action", "reference"))
    ff, gain, damping = (torch.as_tensor(x) for x in col.gain_schedule([p[1] for p in plans], n))
    pert = torch.as_tensor(np.stack([p[2] for p in plans]))
    law = JacobianController(JacobianConfig(rotation_weight_mm_per_rad=CFG.rotation_weight_mm_per_rad), params)
    worst = {"logged": 0.0, "one step late": 0.0}
    for t in range(n - 1):
        for name, now, nxt in (("logged", ref[:, t], ref[:, t + 1]), ("one step late", ref[:, t + 1], ref[:, t + 1])):
            a = law.law(obs[:, t], now, nxt, ff[t][:, None], gain[t][:, None], damping[t] ** 2) + pert[:, t]
            a = col.constrain_action(a, params.max_motor_speed_mm_s)
            worst[name] = max(worst[name], float((a - action[:, t]).abs().max()))
    assert worst["logged"] < 2e-3  # mm/s: float32 rounding of the logged observations
    assert worst["one step late"] > 0.1


def test_collection_is_deterministic_spans_the_letters_speeds_and_is_constrained(collected):
    again = col.collect(CFG)["arrays"]
    for k, a in collected["arrays"].items():
        np.testing.assert_array_equal(a, again[k])
    other = col.collect(CollectionConfig(n_sessions=3, duration_s=8.0, seed=8))["arrays"]
    assert not np.array_equal(other["reference"], collected["arrays"]["reference"])
    np.testing.assert_allclose(collected["arrays"]["action"].reshape(-1, 3, 3).sum(-1), 0, atol=1e-4)
    speeds = [p["speed_mm_s"] for s in col.collect(CollectionConfig(n_sessions=8, duration_s=10.0))["meta"]["pieces"]
              for p in s]
    assert min(speeds) < 23.0 and max(speeds) > 58.0  # slower and faster than the letters


def test_no_piece_runs_along_a_test_path():
    """The exclusion rule rejects a piece laid on a letter, keeps one that crosses it, and the shipped rule leaves
    every session of a collection clear of every test path."""
    excluded = col.excluded_paths()
    o = letter("O", 23.0).poses[:, :3]
    assert col.longest_run_near(o[:200], excluded, 5.0) > 30.0
    assert col.longest_run_near(o[:200] + [0.0, 0.0, -20.0], excluded, 5.0) == 0.0  # 20 mm inside the plane
    cfg = CollectionConfig(n_sessions=4, duration_s=20.0, seed=1)
    for positions, _, _ in col.session_plans(cfg):
        assert col.longest_run_near(positions, excluded, cfg.exclusion_mm) < cfg.exclusion_run_mm
    assert set(col.EXCLUDED_PATHS) == set(LETTERS) | {"figure8"}


def test_unreachable_placements_are_refused_with_a_clear_message():
    origin, u, w = col.drawing_plane(RobotParams())
    outwards = origin + np.arange(20)[:, None] * 5.0 * np.cross(u, w)  # off the workspace's outer boundary
    with pytest.raises(ValueError, match="session 0's reference leaves the reachable workspace at step"):
        col.reference_poses(outwards[None], RobotParams(), CFG)
    with pytest.raises(ValueError, match="path_types"):
        CollectionConfig(path_types=("spiral",))
    with pytest.raises(ValueError, match="mode_probability"):
        CollectionConfig(mode_probability=(0.5, 0.5, 0.5))


def test_version_1_files_are_refused_with_how_to_regenerate(collected, tmp_path):
    import json
    import zipfile

    path = data.save(data.from_collection(collected), tmp_path / "d.npz")
    with zipfile.ZipFile(path) as z:
        kept = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(str(np.load(path)["meta"][()]))
    meta["format_version"] = 1
    buf = __import__("io").BytesIO()
    np.save(buf, np.array(json.dumps(meta)))
    kept["meta.npy"] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        for n, b in kept.items():
            if n != "reference.npy":
                z.writestr(n, b)
    with pytest.raises(data.DatasetError, match="version 1 has no commanded references.*make-data"):
        data.load(path)
