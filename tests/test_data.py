import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tdcr_lite import data
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.dataset_check import FLIP_TOLERANCE, MAX_FLIP_FRACTION, check_shipped_dataset, compare_datasets
from tdcr_lite.robot import OBS_SLICES, RobotParams

DEFAULT_DATA = artefacts.path(artefacts.DATASET)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / DEFAULT_DATA


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=4, duration_s=4.0, seed=1)), command="test")


@pytest.mark.regenerates
def test_shipped_sample_is_small_valid_and_regenerates_from_its_own_config():
    assert SAMPLE.stat().st_size < 10 * 2**20
    ds = data.load(SAMPLE)
    assert len(ds.session_ids) >= 8 and ds.meta["rate_hz"] == 50.0
    check = check_shipped_dataset(SAMPLE)
    assert check["matches"], check


def _copy(ds: data.Dataset, **arrays) -> data.Dataset:
    return data.Dataset(**{**ds.arrays(), **arrays}, meta=ds.meta)


def test_regeneration_allows_encoder_flips_and_nothing_else(tiny):
    """An encoder flip (a motor reading one count off, its velocity with it, the actions following) is what other
    CPU kernels change; any other difference is refused."""
    count = RobotParams().encoder_resolution_mm
    assert compare_datasets(tiny, tiny)["matches"]
    obs, action = tiny.obs.copy(), tiny.action.copy()
    row, motor = 10, OBS_SLICES["motor_mm"].start + 2
    obs[row, motor] += count
    obs[row, OBS_SLICES["motor_velocity_mm_s"].start + 2] += count / RobotParams().dt_s
    action[row] += 0.5 * FLIP_TOLERANCE
    flipped = compare_datasets(tiny, _copy(tiny, obs=obs, action=action))
    assert flipped["matches"] and flipped["encoder_flip_rows"] == 1, flipped
    assert flipped["flip_sessions"] == [int(tiny.session[row])]
    obs2 = obs.copy()
    obs2[row, motor] += 0.4 * count  # not a whole count
    assert not compare_datasets(tiny, _copy(tiny, obs=obs2, action=action))["matches"]
    action2 = action.copy()
    action2[row] += 2 * FLIP_TOLERANCE  # more than a flip does
    assert not compare_datasets(tiny, _copy(tiny, obs=obs, action=action2))["matches"]
    pose = tiny.true_pose.copy()
    pose[np.nonzero(tiny.session != tiny.session[row])[0][0], 0] += 1e-3  # in a session without a flip
    assert not compare_datasets(tiny, _copy(tiny, obs=obs, action=action, true_pose=pose))["matches"]
    many = tiny.obs.copy()
    rows = np.arange(0, len(many), max(1, int(1 / MAX_FLIP_FRACTION) // 2))  # twice the allowed share
    many[rows, motor] += count
    assert not compare_datasets(tiny, _copy(tiny, obs=many))["matches"]
    assert not compare_datasets(tiny, _copy(tiny, step=tiny.step + 1))["matches"]


def test_save_load_round_trip(tiny, tmp_path):
    path = data.save(tiny, tmp_path / "d.npz")
    back = data.load(path)
    for k, a in tiny.arrays().items():
        np.testing.assert_array_equal(back.arrays()[k], a)
    assert back.meta["collection"]["seed"] == 1 and back.meta["command"] == "test"
    assert back.meta["robot_params"]["pitch_radius_mm"] == 42.0
    assert len(back.meta["sessions"]) == 4
    assert not list(tmp_path.glob("*.tmp"))


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(data.DatasetError, match=r"nothere\.npz: dataset file not found"):
        data.load(tmp_path / "nothere.npz")


def test_truncated_file_is_detected(tiny, tmp_path):
    path = data.save(tiny, tmp_path / "d.npz")
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(data.DatasetError, match=r"d\.npz: unreadable dataset archive"):
        data.load(path)


def _rewrite(path, **changes):
    """Rewrite an archive with some entries replaced (a tampering or version change)."""
    with np.load(path, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    entries.update(changes)
    with open(path, "wb") as f:
        np.savez_compressed(f, **entries)


def test_tampered_array_is_detected(tiny, tmp_path):
    path = data.save(tiny, tmp_path / "d.npz")
    obs = tiny.obs.copy()
    obs[10, 3] += 1.0
    _rewrite(path, obs=obs)
    with pytest.raises(data.DatasetError, match=r"d\.npz: array 'obs' does not match its SHA-256"):
        data.load(path)


def test_wrong_version_is_rejected(tiny, tmp_path):
    path = data.save(tiny, tmp_path / "d.npz")
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"][()]))
    meta["format_version"] = 99
    _rewrite(path, meta=np.array(json.dumps(meta)))
    with pytest.raises(data.DatasetError, match=r"d\.npz: meta.format_version is 99; this tdcr_lite reads version 2"):
        data.load(path)


def test_missing_array_and_foreign_archive_are_rejected(tiny, tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(data.DatasetError, match="no 'meta' entry"):
        data.load(path)
    path = data.save(tiny, tmp_path / "d.npz")
    with zipfile.ZipFile(path) as z:
        kept = {n: z.read(n) for n in z.namelist() if n != "action.npy"}
    with zipfile.ZipFile(path, "w") as z:
        for n, b in kept.items():
            z.writestr(n, b)
    with pytest.raises(data.DatasetError, match=r"missing array\(s\) \['action'\]"):
        data.load(path)


def test_invalid_arrays_are_refused_at_save(tiny, tmp_path):
    bad = data.Dataset(**{**tiny.arrays(), 'obs': tiny.obs[:, :20]}, meta=tiny.meta)
    with pytest.raises(data.DatasetError, match=r"array 'obs' has shape"):
        data.save(bad, tmp_path / "bad.npz")
    nan = tiny.obs.copy()
    nan[0, 0] = np.nan
    with pytest.raises(data.DatasetError, match="NaN or inf"):
        data.save(data.Dataset(**{**tiny.arrays(), 'obs': nan}, meta=tiny.meta), tmp_path / "b.npz")
    assert not (tmp_path / "bad.npz").exists()


def test_interrupted_save_keeps_the_previous_file(tiny, tmp_path, monkeypatch):
    path = data.save(tiny, tmp_path / "d.npz")
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        data.save(tiny, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test_same_seed_same_data_different_seed_different_data():
    a = collect(CollectionConfig(n_sessions=2, duration_s=2.0, seed=4))["arrays"]
    b = collect(CollectionConfig(n_sessions=2, duration_s=2.0, seed=4))["arrays"]
    c = collect(CollectionConfig(n_sessions=2, duration_s=2.0, seed=5))["arrays"]
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["obs"], c["obs"])


def test_splits_are_whole_sessions_disjoint_and_seeded():
    ids = list(range(12))
    split = data.split_sessions(ids, seed=0)
    assert sorted(split["train"] + split["val"] + split["test"]) == ids
    assert len(split["val"]) == len(split["test"]) == 2
    assert data.split_sessions(ids, seed=0) == split
    assert data.split_sessions(ids, seed=1) != split
    with pytest.raises(ValueError, match="cannot make"):
        data.split_sessions([0, 1], 0.3, 0.3)


def test_select_keeps_whole_sessions(tiny):
    sub = tiny.select([2, 0])
    assert sub.session_ids == [2, 0]
    np.testing.assert_array_equal(sub.obs[: 200], tiny.obs[tiny.rows(2)])
    with pytest.raises(KeyError, match="session 7"):
        tiny.rows(7)


def test_normalisation_uses_the_training_split_only(tiny):
    norm = data.normalization(tiny, [0, 1])
    changed = data.Dataset(**{**tiny.arrays(), 'obs': tiny.obs.copy(), 'action': tiny.action.copy()}, meta=tiny.meta)
    held_out = np.isin(changed.session, [2, 3])
    changed.obs[held_out] += 1000.0
    changed.action[held_out] *= -5.0
    same = data.normalization(changed, [0, 1])
    for k in ("obs_mean", "obs_std", "action_mean", "action_std", "delta_mean", "delta_std"):
        np.testing.assert_array_equal(getattr(same, k), getattr(norm, k))
    assert not np.allclose(data.normalization(changed, [0, 1, 2]).obs_mean, norm.obs_mean)
    # Deltas never straddle two sessions, and the statistics survive a dict round trip.
    back = data.Normalization.from_dict(json.loads(json.dumps(norm.to_dict())))
    np.testing.assert_array_equal(back.delta_std, norm.delta_std)
    assert (norm.obs_std > 0).all() and back.sessions == [0, 1]
