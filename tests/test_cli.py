import dataclasses
import json
from pathlib import Path

import pytest

from tdcr_lite.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_make_data_then_info(tmp_path, capsys):
    out = tmp_path / "d.npz"
    assert main(["make-data", "--sessions", "3", "--duration", "2", "--seed", "2", "--out", str(out)]) == 0
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "3 sessions, 300 steps" in text
    assert "made by: tdcr-lite make-data --sessions 3 --duration 2 --seed 2" in text


def test_bad_input_gives_a_message_and_exit_code_2(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.npz")]) == 2
    assert "missing.npz: dataset file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["make-data", "--sessions", "0", "--out", str(tmp_path / "x.npz")])
    assert exit_.value.code == 2 and "argument --sessions" in capsys.readouterr().err


def test_track_a_user_reference_and_reject_one_outside(tmp_path, capsys):
    import numpy as np

    from tdcr_lite import trajectories

    ref = trajectories.letter("line", 58.0).poses[::3]  # 3.5 mm per step: within what the robot moves
    np.save(tmp_path / "ref.npy", ref)
    assert main(["track", "--reference", str(tmp_path / "ref.npy"), "--out", str(tmp_path / "tip.npy")]) == 0
    assert "position error" in capsys.readouterr().out
    assert np.load(tmp_path / "tip.npy").shape == (len(ref) - 1, 3)
    ref[:, 2] += 300.0  # the whole line 300 mm above the workspace
    np.save(tmp_path / "far.npy", ref)
    assert main(["track", "--reference", str(tmp_path / "far.npy")]) == 2
    assert "outside the reachable workspace" in capsys.readouterr().err


def test_track_with_the_shipped_policy_and_the_swept_jacobian(tmp_path, capsys):
    import numpy as np

    from tdcr_lite import trajectories

    ref = trajectories.letter("line", 58.0).poses[::4]
    np.save(tmp_path / "ref.npy", ref)
    assert main(["track", "--reference", str(tmp_path / "ref.npy"), "--controller", "policy"]) == 0
    assert "position error" in capsys.readouterr().out
    sweep = json.loads(Path("figures/jacobian_sweep.json").read_text())["best"]["feedback"]
    assert main(["track", "--reference", str(tmp_path / "ref.npy"), "--mode", "feedback"]) == 0
    assert f"K = {sweep['gain_per_s']:g} /s, damping {sweep['damping']:g}" in capsys.readouterr().out
    assert main(["track", "--letter", "line", "--sweep", str(tmp_path / "none.json")]) == 2
    assert "no Jacobian sweep found" in capsys.readouterr().err


def test_train_policy_overrides_reach_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "p.pt"
    assert main(["train-policy", "--name", "position_only", "--iterations", "2", "--horizon", "10",
                 "--motion-weight", "0.002", "--action-weight", "0.5", "--out", str(out)]) == 0
    assert f"wrote {out}: 2 iterations" in capsys.readouterr().out
    from tdcr_lite.policy import load_policy

    policy, payload = load_policy(out)
    train = payload["meta"]["configs"]["train"]
    assert (train["iterations"], train["horizon_steps"], train["motion_weight"], train["action_weight"]) == (2, 10, 0.002, 0.5)
    assert policy.config.position_only


def test_train_policy_trains_one_checkpoint_per_seed_each_as_alone(tmp_path, capsys):
    assert main(["train-policy", "--name", "augmented", "--seeds", "3", "5", "--iterations", "2", "--horizon", "10",
                 "--out", str(tmp_path / "aug_seed{seed}.pt")]) == 0
    printed = capsys.readouterr().out
    from tdcr_lite.policy import load_policy

    for seed in (3, 5):
        assert f"wrote {tmp_path / f'aug_seed{seed}.pt'}: 2 iterations" in printed
        _, payload = load_policy(tmp_path / f"aug_seed{seed}.pt")
        assert payload["meta"]["configs"]["train"]["seed"] == seed and "stack_seeds" not in payload["meta"]


@pytest.mark.parametrize("args, message", [
    (["--iterations", "5"], "--iterations change the shipped configuration"),
    (["--name", "augmented", "--action-weight", "0.5", "--horizon", "10"], "--action-weight, --horizon change"),
    (["--iterations", "-1"], "argument --iterations: expected an integer >= 1, got '-1'"),
    (["--iterations", "0", "--out", "x.pt"], "argument --iterations: expected an integer >= 1, got '0'"),
    (["--action-weight", "nan", "--out", "x.pt"], "argument --action-weight: expected a finite number >= 0"),
    (["--motion-weight", "-1", "--out", "x.pt"], "argument --motion-weight: expected a finite number >= 0"),
    (["--horizon", "inf", "--out", "x.pt"], "argument --horizon: expected an integer >= 1"),
])
def test_train_policy_refuses_bad_numbers_and_never_rewrites_a_shipped_checkpoint_with_another_configuration(
        args, message, capsys):
    shipped = {p: p.read_bytes() for p in sorted((ROOT / "data_sample").glob("policy_*.pt"))}
    try:
        code = main(["train-policy", *args])
    except SystemExit as exc:  # argparse's own refusal of a malformed number
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and "Traceback" not in "".join(err)
    assert {p: p.read_bytes() for p in shipped} == shipped


@pytest.mark.parametrize("args, env, message", [
    (["--threads", "0"], {}, "argument --threads: expected an integer from 1 to 256, got '0'"),
    (["--threads", "-3"], {}, "argument --threads: expected an integer from 1 to 256, got '-3'"),
    ([], {"TDCR_THREADS": "abc"}, "TDCR_THREADS: expected an integer from 1 to 256, got 'abc'"),
    ([], {"TDCR_THREADS": "0"}, "TDCR_THREADS: expected an integer from 1 to 256, got 0"),
])
def test_bad_thread_counts_get_one_line_and_exit_2(args, env, message, monkeypatch, capsys):
    """A thread count is checked where it enters, before any work (the environment's as well as the flag's)."""
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    try:
        code = main([*args, "info", str(ROOT / "data_sample" / "tdcr_sample.npz")])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1] and "Traceback" not in "".join(err)


@pytest.mark.parametrize("device", ["tpu", "meta", "cuda:x", "cuda:99"])
def test_a_device_that_is_not_there_is_refused_before_any_work(device, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train-surrogate", "--device", device, "--iterations", "1", "--out", str(tmp_path / "s.pt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and "argument --device" in err[-1] and not (tmp_path / "s.pt").exists()


def test_a_relative_out_is_relative_to_the_current_folder_and_a_missing_data_file_is_never_made(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["train-policy", "--name", "position_only", "--iterations", "1", "--horizon", "5", "--out", "p.pt"]) == 0
    assert (tmp_path / "p.pt").is_file() and not (ROOT / "p.pt").exists()
    (tmp_path / "folder.pt").mkdir()
    with pytest.raises(SystemExit) as exit_:
        main(["train-policy", "--name", "augmented", "--iterations", "1", "--out", "folder.pt"])
    assert exit_.value.code == 2 and "--out: folder.pt: is a folder" in capsys.readouterr().err
    assert main(["reproduce", "--data", "typo.npz", "--out", str(tmp_path / "figs")]) == 2
    assert "typo.npz: dataset file not found" in capsys.readouterr().err and not (tmp_path / "typo.npz").exists()


def test_a_diverging_training_fails_and_leaves_the_checkpoint_as_it_was(tmp_path, monkeypatch):
    from tdcr_lite import bptt, data, surrogate
    from tdcr_lite.paper import artefacts, config
    from tdcr_lite.train_policy import PolicyTrainConfig, TrainingDiverged, train

    pcfg = config.SHIPPED["augmented"].policy
    small = PolicyTrainConfig(iterations=2, batch_size=2, horizon_steps=5, val_every=1, val_windows=2)
    ds, model = data.load(artefacts.path(artefacts.DATASET)), surrogate.load(artefacts.path(artefacts.SURROGATE))[0]
    out = tmp_path / "p.pt"
    train(ds, model, pcfg, small, out, progress=False)
    before = out.read_bytes(), (tmp_path / "p.last.pt").read_bytes()
    rollout = bptt.rollout

    def diverging(*a, **k):
        r = rollout(*a, **k)
        r.objective = r.objective * float("nan")
        return r

    monkeypatch.setattr(bptt, "rollout", diverging)
    with pytest.raises(TrainingDiverged, match="diverged at iteration 1"):
        train(ds, model, pcfg, dataclasses.replace(small, iterations=3, seed=1), out, resume=False, progress=False)
    assert (out.read_bytes(), (tmp_path / "p.last.pt").read_bytes()) == before


def test_setpoint_hold_needs_a_sweep(tmp_path, capsys):
    assert main(["setpoint-hold", "--sweep", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "none.json: no Jacobian sweep found" in err and "jacobian-sweep" in err
    (tmp_path / "bad.json").write_text('{"rows": []}')
    assert main(["setpoint-hold", "--sweep", str(tmp_path / "bad.json"), "--out", str(tmp_path)]) == 2
    assert "bad.json" in capsys.readouterr().err
    assert not (tmp_path / "setpoint_hold.json").exists()


def test_track_several_references_in_one_batch(tmp_path, capsys):
    import numpy as np

    from tdcr_lite import path_ik, trajectories
    from tdcr_lite.evaluation import track
    from tdcr_lite.jacobian import JacobianConfig, JacobianController

    refs = [trajectories.letter("line", 58.0).poses[::4], trajectories.letter("T", 58.0).poses[::4]]
    for k, ref in enumerate(refs):
        np.save(tmp_path / f"ref{k}.npy", ref)
    paths = [str(tmp_path / f"ref{k}.npy") for k in range(2)]
    assert main(["track", "--reference", *paths, "--mode", "feedback", "--gain", "5", "--damping", "0.3"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "position error" in line]
    assert [line.split(":")[0] for line in lines] == paths
    ctrl = JacobianController(JacobianConfig(mode="feedback", gain_per_s=5.0, damping=0.3))
    for line, ref, path in zip(lines, refs, paths):  # the same run as alone
        xi, _ = path_ik.solve_path_ik(ref[:, :3])
        alone = track(ctrl, trajectories.Reference(path, float("nan"), ref, xi))
        assert f"position error {alone.position_mm:.2f} mm" in line
    assert main(["track", "--reference", *paths, "--out", str(tmp_path / "tip.npy")]) == 2
    assert "--out: saves one tip path; got 2 references" in capsys.readouterr().err


def test_the_built_in_letters_round_trip_through_a_reference_file(tmp_path, capsys):
    """A reference the package made itself is accepted: every letter at every speed, saved as .npy and as .csv,
    reads back as the same array and passes the check (one batched check of all 15, as `track --reference` makes
    it); at the fastest speed (the shortest runs) `track --reference` tracks them with the errors of --letter (the
    first point, where the check used to fail for R and B, is reached before the path is checked)."""
    import numpy as np

    from tdcr_lite import reference_files, trajectories

    letters = list(trajectories.LETTERS)
    paths = {}
    for speed in trajectories.SPEEDS_MM_S:
        for name in letters:
            poses = trajectories.letter(name, speed).poses
            stem = tmp_path / f"{name}_{speed:g}"
            np.save(f"{stem}.npy", poses)
            np.savetxt(f"{stem}.csv", poses, delimiter=",", header="x,y,z,rx,ry,rz")
            assert np.array_equal(reference_files.read_reference(f"{stem}.csv"), poses)
            assert np.array_equal(reference_files.read_reference(f"{stem}.npy"), poses)
            paths[name, speed] = f"{stem}.npy"
    checked = reference_files.check_references([reference_files.read_reference(p) for p in paths.values()],
                                               names=[str(p) for p in paths.values()])
    assert len(checked) == 15
    jac = ["--mode", "feedback", "--gain", "5", "--damping", "0.3"]

    def errors():
        return [line.split(": ", 1)[1] for line in capsys.readouterr().out.splitlines() if "position error" in line]

    fastest = max(trajectories.SPEEDS_MM_S)
    assert main(["track", "--letter", *letters, "--speed", f"{fastest:g}", *jac]) == 0
    by_letter = errors()
    assert main(["track", "--reference", *(paths[n, fastest] for n in letters), *jac]) == 0
    assert errors() == by_letter and len(by_letter) == len(letters)


BAD_REFERENCES = {  # file name -> (content, what the one-line error must say)
    "letters.csv": ("x,y,z,rx,ry,rz\n1,2,3,a,b,c\n", "letters.csv: line 2: expected 6 numbers"),
    "short.csv": ("1,2,3,4,5,6\n1,2,3\n", "short.csv: line 2: expected 6 numbers (x, y, z mm, rx, ry, rz rad), got 3"),
    "empty.csv": ("", "empty.csv: the reference file is empty"),
    "header.csv": ("x,y,z,rx,ry,rz\n", "header.csv: the reference file is empty"),
}


@pytest.mark.parametrize("name", sorted(BAD_REFERENCES))
def test_a_bad_reference_file_gets_one_line_naming_the_file_and_the_line(name, tmp_path, capsys):
    import warnings

    content, message = BAD_REFERENCES[name]
    (tmp_path / name).write_text(content)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["track", "--reference", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not caught  # no numpy warning on the way


def test_an_unreadable_sweep_or_checkpoint_gets_one_line_naming_the_file(tmp_path, capsys):
    import pickle
    import warnings

    (tmp_path / "sweep.json").write_text("{not json")
    assert main(["track", "--letter", "line", "--sweep", str(tmp_path / "sweep.json")]) == 2
    err = capsys.readouterr().err
    assert "sweep.json: cannot read the Jacobian sweep" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "bad.pt").write_bytes(pickle.dumps({"a": object}))  # a pickle with code in it, not weights
    (tmp_path / "cut.pt").write_bytes(Path("data_sample/policy_augmented.pt").read_bytes()[:300])
    for name in ("bad.pt", "cut.pt"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert main(["track", "--letter", "line", "--controller", "policy", "--policy", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert f"{name}: unreadable checkpoint" in err and len(err.strip().splitlines()) == 1
        assert "weights_only" not in err and not caught


def test_the_cli_explains_itself(capsys):
    """The top-level help lists every command with a line and its typical time; every option of every command has
    help text, and its default is shown (or stated in the help)."""
    import argparse

    from tdcr_lite.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    for name, sub in commands.choices.items():
        line = next(c for c in commands._choices_actions if c.dest == name).help
        assert name in top and line and (" s" in line or " min" in line or " h" in line), name
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.option_strings or action.dest}: no help text"
            shows_default = (issubclass(sub.formatter_class, argparse.ArgumentDefaultsHelpFormatter)
                             or "default" in action.help or action.default in (None, False))
            assert shows_default, f"{name} {action.option_strings}: default not shown"
    with pytest.raises(SystemExit):
        main(["track", "--help"])
    track_help = capsys.readouterr().out
    assert "one per 20 ms" in track_help and "rotation vector" in track_help and "(269.0, -46.6, 517.1) mm" in track_help


def test_the_shipped_sample_reference_tracks(capsys):
    assert main(["track", "--reference", "data_sample/reference_O_38mm_s.csv", "--mode", "feedback", "--gain", "5",
                 "--damping", "0.3"]) == 0
    assert "reference_O_38mm_s.csv: 414 steps, position error" in capsys.readouterr().out
