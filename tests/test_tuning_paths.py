"""The tuning set: shapes with corners placed by the module's rules, clear of every test path, reachable."""
import numpy as np
import pytest

from tdcr_lite import test_paths, trajectories, tuning_paths
from studies.heldout import load_family
from tdcr_lite.robot import RobotParams


@pytest.fixture(scope="module")
def test_paths_mm():
    params = RobotParams()
    letters = [trajectories.letter_points(n, 1.0, params) for n in trajectories.LETTERS]
    family = [test_paths.to_3d(test_paths.resample(p.plane_mm, 1.0), params, p.depth_mm) for p in load_family()]
    return letters + family


def test_the_stored_offsets_are_what_the_placement_rule_finds(test_paths_mm):
    for name in tuning_paths.SHAPES:
        assert tuning_paths.place(name, test_paths_mm) == tuning_paths.OFFSETS_MM[name], name


def test_the_shapes_have_corners_and_keep_clear_of_every_test_path(test_paths_mm):
    params = RobotParams()
    for name in tuning_paths.SHAPES:
        ref = tuning_paths.reference(name, 38.0)
        points = ref.poses[:, :3]
        assert not test_paths.clear(points, test_paths_mm[:1] + [points[::-1]], [])  # the check can fail
        assert test_paths.clear(points, test_paths_mm, []), name
        heading = np.diff(points, axis=0)
        heading /= np.linalg.norm(heading, axis=1, keepdims=True)
        turn = np.degrees(np.arccos(np.clip((heading[1:] * heading[:-1]).sum(1), -1, 1)))
        corners = (np.convolve(turn, np.ones(8), "same") > 45).astype(int)  # about 90-120 deg over 4 mm
        assert np.count_nonzero(np.diff(corners) == 1) >= (3 if name == "square" else 2), name
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        assert np.allclose(steps, 38.0 * params.dt_s, rtol=0.02)  # one step of the speed per control period


def test_the_set_is_the_figure_eight_and_the_shapes_at_every_speed():
    refs = tuning_paths.references(58.0)
    assert [r.name for r in refs] == list(tuning_paths.TUNING_SET) == ["figure8", "square", "triangle"]
    assert np.array_equal(refs[0].poses, trajectories.letter("figure8", 58.0).poses)
    assert all(r.speed_mm_s == 58.0 for r in refs)
    assert not set(tuning_paths.TUNING_SET) & set(trajectories.LETTERS)
    with pytest.raises(ValueError, match="unknown tuning shape 'R'"):
        tuning_paths.reference("R", 38.0)
