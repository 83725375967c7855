"""The speed benchmarks (benchmarks/) and the investigations (research/) print figures and assert nothing; these
tests keep them runnable: every one loads and parses its command line, every investigation runs on a tiny setting,
and the helpers the investigations rely on do what their figures assume."""
import importlib.util
import sys
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parent.parent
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
    ("chaos_source", ["--letters", "line", "--speeds", "58"], "no_encoder_steps   largest"),
    ("chaos_source", ["--trace", "line", "58"], "no_encoder_steps   100:"),
    ("recurrent_policy", ["--seeds", "0", "--iterations", "2", "--workdir", "{tmp}"],
     "recurrent seed 0, 2 iterations: figure eight"),
    ("distill", ["--seeds", "0", "--rounds", "2", "--windows", "2", "--steps", "3", "--fit-steps", "2", "--workdir",
                 "{tmp}", "--out", "{tmp}/results.json"], "distilled seed 0 rounds 2"),
])
def test_every_investigation_runs_on_a_tiny_setting(script, argv, expect, tmp_path, capsys):
    """A smoke run of each research/ script (a tiny training, one shape or one variant): it runs to its printed
    figures, which is what its documented findings were read from."""
    _load(script).main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert expect in capsys.readouterr().out


def test_the_kernel_spread_compares_each_kind_of_statistic_by_its_largest_relative_difference():
    spread = _load("seed_kernel_spread").spread
    stored = {"seeds": [0, 1], "position_mm": {"23.0": {"per_seed": [10.0, 20.0], "mean": 15.0, "sd": 5.0,
                                                        "interval": [12.0, 18.0]}}, "failed_holds": 0}
    live = {"seeds": [0, 1], "position_mm": {"23.0": {"per_seed": [10.1, 20.0], "mean": 15.05, "sd": 5.0,
                                                      "interval": [12.0, 18.36]}}, "failed_holds": 0}
    out = spread(live, stored)
    assert out == pytest.approx({"per_seed": 0.01, "mean": 0.05 / 15, "sd": 0.0, "interval": 0.02})
    assert spread({"point": 0.5, "interval": [0.4, 0.6]}, {"point": 0.5, "interval": [0.4, 0.5]}) \
        == pytest.approx({"point": 0.0, "interval": 0.2})


def test_a_research_script_run_from_the_command_line_keeps_its_printout(tmp_path, monkeypatch, capsys):
    """run_recorded prints as usual and keeps the command and every printed line in its printout file, one file per
    command line; a run that fails leaves the last complete printout as it was."""
    spec = importlib.util.spec_from_file_location("research_levers", ROOT / "research" / "_levers.py")
    levers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(levers)
    monkeypatch.setattr(levers, "PRINTOUTS", tmp_path)

    def main(argv):
        print(f"lever {argv[-1]}: 12.34 mm")

    path = levers.run_recorded(main, "research/some_study.py", ["--variants", "a b", "--x"])
    assert path == tmp_path / "some_study_variants_a_b_x.txt"
    assert path.read_text() == "$ python research/some_study.py --variants a b --x\nlever --x: 12.34 mm\n"
    assert capsys.readouterr().out == "lever --x: 12.34 mm\n"

    def fails(argv):
        print("half a run")
        raise RuntimeError("stopped")

    with pytest.raises(RuntimeError):
        levers.run_recorded(fails, "research/some_study.py", ["--variants", "a b", "--x"])
    assert path.read_text().endswith("lever --x: 12.34 mm\n")
