"""The speed benchmarks (benchmarks/) and the investigations (research/) print figures and assert nothing; these
tests keep them runnable: every one loads and parses its command line, every investigation runs on a tiny setting,
and the helpers the investigations rely on do what their figures assume."""
import importlib.util
import sys
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parent.parent
SMOKE_STEPS = 25  # reference steps a smoke run tracks (0.5 s at 50 Hz)
SMOKE_HOLD_S = 0.2  # s, its hold of the first pose (the evaluation's is evaluation.HOLD_S)
CHAOS_SHORT = ["--settle", str(SMOKE_HOLD_S), "--steps", str(SMOKE_STEPS)]  # the same, as chaos_source's options
SCRIPTS = {p.stem: p for folder in ("benchmarks", "research") for p in (ROOT / folder).glob("*.py")
           if not p.name.startswith("_")}  # a leading underscore: a helper module, not a script


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"script_{name}", SCRIPTS[name])
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # where a dataclass defined in the script looks itself up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_every_benchmark_loads_and_parses_its_command_line(script, capsys):
    with pytest.raises(SystemExit) as exit_:
        _load(script).main(["--help"])
    assert exit_.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_tuning_shapes_are_placed_like_the_letters_and_reachable():
    import numpy as np

    from tdcr_lite import trajectories

    shapes = _load("tuning_shapes")
    origin, u, w = trajectories.drawing_plane()
    tuning = shapes.reference("figure8", 38.0)
    assert np.array_equal(tuning.poses, trajectories.letter("figure8", 38.0).poses)
    rect = shapes.reference("rectangle", 58.0)  # check_reference inside: raises if the robot cannot reach it
    plane = (rect.poses[:, :3] - origin) @ np.stack([u, w], 1)
    assert np.allclose(np.ptp(plane, 0), [80.0, 120.0], atol=3.0)  # the letters' box, corners rounded
    assert np.allclose(plane.mean(0), 0.0, atol=10.0)  # centred on the home tip, as the letters are
    steps = np.linalg.norm(np.diff(rect.poses[:, :3], axis=0), axis=1)
    assert np.allclose(steps, 58.0 * 0.02, rtol=0.02)  # one step of the speed per control period
    with pytest.raises(ValueError, match="unknown shape"):
        shapes.strokes("square")


@pytest.mark.parametrize("script, argv, expect", [
    # torsion through RobotParams: the twisted robot holds a setpoint at rising gains
    ("jacobian_robot_levers", ["--variants", "torsion_0p2", "--setpoint-hold"], "session 0 feedback"),
    ("surrogate_levers", ["--variants", "shipped_data", "--kinds", "mlp", "--iterations", "2", "--workdir", "{tmp}"],
     "mlp: 1 / 50 / 250 steps"),
    ("tuning_shapes", ["--shapes", "rectangle", "--speeds", "58"], "rectangle     augmented / jacobian_hybrid"),
    ("amortisation", ["--levers", "lr_3e-3", "--seeds", "0", "--iterations", "2", "--workdir", "{tmp}", "--out",
                      "{tmp}/results.json"], "lr_3e-3        figure eight"),
    ("chaos_source", ["--letters", "line", "--speeds", "58", *CHAOS_SHORT], "no_encoder_steps   largest"),
    ("chaos_source", ["--trace", "line", "58", *CHAOS_SHORT], "no_encoder_steps   33: "),  # its last step
    ("recurrent_policy", ["--seeds", "0", "--iterations", "2", "--workdir", "{tmp}"],
     "recurrent seed 0, 2 iterations: figure eight"),
    ("distill", ["--seeds", "0", "--rounds", "2", "--windows", "2", "--steps", "3", "--fit-steps", "2", "--workdir",
                 "{tmp}", "--out", "{tmp}/results.json"], "distilled seed 0 rounds 2"),
])
def test_every_investigation_runs_on_a_tiny_setting(script, argv, expect, tmp_path, capsys, monkeypatch):
    """A smoke run of each research/ script (a tiny training, one shape or one variant, and closed loops cut
    short: `short_closed_loops`): it runs to its printed figures, which is what its documented findings were read
    from."""
    short_closed_loops(monkeypatch)
    _load(script).main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert expect in capsys.readouterr().out




def short_closed_loops(monkeypatch) -> None:
    """Every path the scripts build (`trajectories.on_ik_grid`, through which every letter goes, and
    `trajectories.reference_from_positions`) keeps only its first SMOKE_STEPS points, and every closed loop
    (`evaluation.track_many`, which `evaluation.track` calls) holds the first pose for SMOKE_HOLD_S: the same
    code paths, in seconds. Patched before a script loads, so its own imports take the short ones. A script's
    worker processes (chaos_source's) take the same setting as options (CHAOS_SHORT)."""
    import importlib
    import pkgutil

    import studies
    import tdcr_lite
    from tdcr_lite import evaluation, trajectories

    # Every package and study module is imported first, with the real functions: a module first imported under
    # the patch would keep the short ones (`from ..evaluation import track_many`) for every later test.
    for package in (tdcr_lite, studies):
        for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if not module.name.endswith("__main__"):
                importlib.import_module(module.name)
    on_grid, from_positions, many = (trajectories.on_ik_grid, trajectories.reference_from_positions,
                                     evaluation.track_many)

    def short_on_grid(name, speed_mm_s, points_mm, *args, **kwargs):
        return on_grid(name, speed_mm_s, points_mm[:SMOKE_STEPS], *args, **kwargs)

    def short_from_positions(points_mm, *args, **kwargs):
        return from_positions(points_mm[:SMOKE_STEPS], *args, **kwargs)

    def short_many(controller, references, *args, **kwargs):  # args: params, session_id, seed, settle_s
        return many(controller, references, *args[:3], **{**kwargs, "settle_s": SMOKE_HOLD_S})

    monkeypatch.setattr(trajectories, "on_ik_grid", short_on_grid)
    monkeypatch.setattr(trajectories, "reference_from_positions", short_from_positions)
    monkeypatch.setattr(evaluation, "track_many", short_many)
