"""Nothing a typo can break: every bad argument or input file of every `tdcr-lite` command ends with exit 2 and
one line naming the argument or file and what was expected, before any work starts; no traceback, no file of the
repository touched, no temporary file left."""
import hashlib
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tdcr_lite import data, trajectories
from tdcr_lite.cli import main
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.paper import artefacts

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / artefacts.CHECKPOINTS["augmented"]


def _tracked() -> dict:
    """{path: sha256} of the shipped data and the stored figures' numbers."""
    files = sorted((ROOT / "data_sample").glob("*")) + sorted((ROOT / "figures").glob("*.json"))
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files if p.is_file()}


def _npy(tmp, name, array):
    np.save(tmp / name, array)
    return str(tmp / name)


def _file(tmp, name, content: bytes):
    (tmp / name).write_bytes(content)
    return str(tmp / name)


def _checkpoint(tmp, name, edit):
    payload = torch.load(POLICY, weights_only=True)
    edit(payload)
    torch.save(payload, tmp / name)
    return str(tmp / name)


def _dataset(tmp, name, sessions=4, meta=None):
    ds = data.from_collection(collect(CollectionConfig(n_sessions=sessions, duration_s=2.0, seed=3)), command="t")
    path = tmp / name
    if meta is None:
        data.save(ds, path)
    else:
        np.savez(path, meta=np.array(meta), **ds.arrays())
    return str(path)


def _huge_archive(tmp, name):
    """An .npz whose one member claims 1.1 GB uncompressed (zeros: a few MB on disk)."""
    path = tmp / name
    chunk = bytes(2**20)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        with z.open("obs.npy", "w", force_zip64=True) as f:
            for _ in range(1100):
                f.write(chunk)
    return str(path)


def _sweep(tmp, name, best):
    import json

    (tmp / name).write_text(json.dumps({"best": best}))
    return str(tmp / name)


def _oracle_dir(tmp):
    (tmp / "oracle_out").mkdir()
    (tmp / "oracle_out" / "table1.json").write_bytes((ROOT / "figures" / "table1.json").read_bytes())
    (tmp / "oracle_out" / "oracle_tuning.json").write_text('{"rows": {"a": {"config": {"bogus": 1}}}, "best": "a"}')
    return str(tmp / "oracle_out")


ROW = {"mode": "hybrid", "gain_per_s": 5.0, "damping": 0.3, "rotation_weight_mm_per_rad": 100.0}
CASES = {  # name: (argv given tmp, what the one line must say)
    "iterations negative": (lambda t: ["train-policy", "--iterations", "-1"], "--iterations: expected an integer >= 1"),
    "iterations zero": (lambda t: ["train-policy", "--iterations", "0", "--out", str(t / "x.pt")], "--iterations"),
    "alpha nan": (lambda t: ["train-policy", "--name", "augmented", "--action-weight", "nan", "--out", str(t / "x.pt")],
                  "--action-weight: expected a finite number >= 0"),
    "alpha negative": (lambda t: ["train-policy", "--name", "augmented", "--action-weight", "-1", "--out",
                                  str(t / "x.pt")], "--action-weight"),
    "beta inf": (lambda t: ["train-policy", "--name", "augmented", "--motion-weight", "inf", "--out", str(t / "x.pt")],
                 "--motion-weight"),
    "horizon zero": (lambda t: ["train-policy", "--name", "augmented", "--horizon", "0", "--out", str(t / "x.pt")],
                     "--horizon"),
    "horizon negative": (lambda t: ["train-policy", "--name", "augmented", "--horizon", "-3", "--out",
                                    str(t / "x.pt")], "--horizon"),
    "override of a shipped checkpoint": (lambda t: ["train-policy", "--name", "augmented", "--iterations", "5"],
                                         "name the checkpoint to write with --out"),
    "seeds without {seed} in --out": (lambda t: ["train-policy", "--name", "augmented", "--seeds", "1", "2", "--out",
                                                 str(t / "x.pt")], "--seeds needs one --name and an --out file name"),
    "seeds of every policy": (lambda t: ["train-policy", "--seeds", "1", "2"], "--seeds needs one --name"),
    "seed negative": (lambda t: ["train-policy", "--name", "augmented", "--seeds", "-1", "--out",
                                 str(t / "x{seed}.pt")], "--seeds"),
    "scheduler without retrain": (lambda t: ["reproduce", "--scheduler", "tcp://localhost:1", "--out", str(t)],
                                  "--scheduler and --workers run the retrain's task graph: they need --retrain"),
    "workers negative": (lambda t: ["reproduce", "--retrain", "--workers", "-1", "--out", str(t)], "--workers"),
    "seeds workers without train": (lambda t: ["seeds", "--workers", "2", "--out", str(t)],
                                    "--scheduler and --workers run the training's task graph: they need --train"),
    "diversity scheduler without train": (lambda t: ["diversity", "--scheduler", "tcp://x:1", "--out", str(t)],
                                          "--scheduler and --workers run the training's task graph: they need --train"),
    "seed tuning workers without train": (lambda t: ["seed-tuning", "--workers", "1", "--out", str(t)],
                                          "--scheduler and --workers run the training's task graph: they need --train"),
    "out is a folder (train-policy)": (lambda t: ["train-policy", "--name", "augmented", "--out", str(t)],
                                       "is a folder"),
    "out is a folder (train-surrogate)": (lambda t: ["train-surrogate", "--out", str(t)], "is a folder"),
    "out is a folder (make-data)": (lambda t: ["make-data", "--out", str(t)], "is a folder"),
    "out is a folder (track)": (lambda t: ["track", "--letter", "O", "--out", str(t)], "is a folder"),
    "out under a file (make-data)": (lambda t: ["make-data", "--out", _file(t, "f", b"x") + "/d.npz"], "is a file"),
    "out is a file (calibrate)": (lambda t: ["calibrate", "--out", _file(t, "f", b"x")], "is a file"),
    "out is a file (jacobian-sweep)": (lambda t: ["jacobian-sweep", "--out", _file(t, "f", b"x")], "is a file"),
    "out is a file (setpoint-hold)": (lambda t: ["setpoint-hold", "--out", _file(t, "f", b"x")], "is a file"),
    "out is a file (reproduce)": (lambda t: ["reproduce", "--out", _file(t, "f", b"x")], "is a file"),
    "threads zero": (lambda t: ["--threads", "0", "info", str(ROOT / artefacts.DATASET)], "--threads"),
    "threads huge": (lambda t: ["--threads", "100000", "info", str(ROOT / artefacts.DATASET)], "--threads"),
    "device tpu": (lambda t: ["train-surrogate", "--device", "tpu", "--out", str(t / "s.pt")], "--device"),
    "device meta": (lambda t: ["train-surrogate", "--device", "meta", "--out", str(t / "s.pt")], "--device"),
    "device cuda:5": (lambda t: ["train-surrogate", "--device", "cuda:5", "--out", str(t / "s.pt")], "--device"),
    "speed nan": (lambda t: ["track", "--letter", "O", "--speed", "nan"], "--speed: expected a number >= 5"),
    "speed inf": (lambda t: ["track", "--letter", "O", "--speed", "inf"], "--speed"),
    "speed huge": (lambda t: ["track", "--letter", "O", "--speed", "1e6"], "--speed"),
    "speed tiny": (lambda t: ["track", "--letter", "O", "--speed", "1e-6"], "--speed"),
    "gain huge, damping zero": (lambda t: ["track", "--letter", "O", "--gain", "1e12", "--damping", "0"], "--gain"),
    "damping zero": (lambda t: ["track", "--letter", "O", "--gain", "5", "--damping", "0"], "--damping"),
    "duration inf": (lambda t: ["make-data", "--duration", "inf", "--out", str(t / "d.npz")], "--duration"),
    "duration nan": (lambda t: ["make-data", "--duration", "nan", "--out", str(t / "d.npz")], "--duration"),
    "duration tiny": (lambda t: ["make-data", "--duration", "0.001", "--out", str(t / "d.npz")], "--duration"),
    "sessions zero": (lambda t: ["make-data", "--sessions", "0", "--out", str(t / "d.npz")], "--sessions"),
    "sessions huge": (lambda t: ["make-data", "--sessions", "100000", "--out", str(t / "d.npz")], "--sessions"),
    "dataset typo (reproduce)": (lambda t: ["reproduce", "--data", str(t / "tdcr_smaple.npz"), "--out", str(t)],
                                 "tdcr_smaple.npz: dataset file not found"),
    "empty .npy reference": (lambda t: ["track", "--reference", _file(t, "e.npy", b"")], "e.npy: not a readable"),
    "string .npy reference": (lambda t: ["track", "--reference", _npy(t, "s.npy", np.array([["a"] * 6] * 3))],
                              "s.npy: expected real numbers"),
    "complex .npy reference": (lambda t: ["track", "--reference", _npy(t, "c.npy", np.zeros((5, 6), complex))],
                               "c.npy: expected real numbers"),
    "rotation of 50 rad": (lambda t: ["track", "--reference", _npy(t, "r.npy", _rotated(50.0))],
                           "r.npy: step 10: rotation vector of 50 rad"),
    "rotation of 1e12 rad": (lambda t: ["track", "--reference", _npy(t, "r.npy", _rotated(1e12))], "r.npy: step 10"),
    "a 377 mm jump": (lambda t: ["track", "--reference", _npy(t, "j.npy", _jumped(377.0))],
                      "j.npy: step 20 moves the tip 377"),
    "200 000 rows": (lambda t: ["track", "--reference", _npy(t, "long.npy", np.zeros((200_000, 6)))],
                     "long.npy: 200000 steps; at most 5000"),
    "random bytes as a dataset": (lambda t: ["info", _file(t, "r.npz", bytes(range(256)) * 40)],
                                  "r.npz: unreadable dataset archive (no zip directory"),
    "a dataset that decompresses to 1.1 GB": (lambda t: ["info", _huge_archive(t, "big.npz")],
                                             "big.npz: its arrays decompress to 1.1 GB"),
    "dataset meta a JSON list": (lambda t: ["info", _dataset(t, "m.npz", meta="[1, 2]")],
                                 "m.npz: meta is a JSON list"),
    "a one-session dataset to train on": (lambda t: ["train-surrogate", "--data", _dataset(t, "one.npz", sessions=1),
                                                     "--out", str(t / "s.pt")], "one.npz: 1 session(s)"),
    "policy without meta": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--policy",
                                       _checkpoint(t, "p.pt", lambda p: p.pop("meta"))],
                            "p.pt: field 'meta' is NoneType"),
    "policy with an unknown config key": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--policy",
                                                     _checkpoint(t, "p.pt", lambda p: p["config"].update(bogus=1))],
                                          "p.pt: config has unknown field(s) ['bogus'] and lacks []"),
    "policy config without a field": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--policy",
                                                 _checkpoint(t, "p.pt", lambda p: p["config"].pop("reference_encoding"))],
                                      "p.pt: config has unknown field(s) [] and lacks ['reference_encoding']"),
    "sweep whose best is a list (track)": (lambda t: ["track", "--letter", "O", "--sweep", _sweep(t, "s.json", [1])],
                                           "s.json: 'best' is a list"),
    "sweep row of the wrong mode (track)": (lambda t: ["track", "--letter", "O", "--sweep",
                                                       _sweep(t, "s.json", {"hybrid": {**ROW, "mode": "feedback"}})],
                                            "s.json: best.hybrid: expected a row of mode 'hybrid'"),
    "sweep gain a string (setpoint-hold)": (lambda t: ["setpoint-hold", "--out", str(t), "--sweep",
                                                       _sweep(t, "s.json", {"hybrid": {**ROW, "gain_per_s": "5"}})],
                                            "s.json: best.hybrid.gain_per_s is '5'; expected a finite number"),
    "sweep not JSON (setpoint-hold)": (lambda t: ["setpoint-hold", "--out", str(t), "--sweep",
                                                  _file(t, "s.json", b"{ no")], "s.json: cannot read"),
    "sweep without best (setpoint-hold)": (lambda t: ["setpoint-hold", "--out", str(t), "--sweep",
                                                      _file(t, "s.json", b"[]")], "s.json: cannot read"),
    "oracle tuning with bad settings": (lambda t: ["oracle", "--what", "floor", "--out", _oracle_dir(t)],
                                        "oracle_tuning.json: not an oracle tuning"),
    "oracle into a folder without Table I": (lambda t: ["oracle", "--out", str(t)], "table1.json: stored file not found"),
    "heldout into a folder without Table I": (lambda t: ["heldout", "--out", str(t)],
                                              "table1.json: stored file not found"),
    "seeds on a missing dataset": (lambda t: ["seeds", "--data", str(t / "gone.npz"), "--out", str(t)], "gone.npz"),
    "tune-policy on a missing dataset": (lambda t: ["tune-policy", "--data", str(t / "gone.npz"), "--out", str(t)],
                                         "gone.npz"),
    "track's tip path as a .pt": (lambda t: ["track", "--letter", "O", "--out", str(t / "x.pt")],
                                  "a tip path is saved as a .npy file"),
    "make-data as a .pt": (lambda t: ["make-data", "--out", str(t / "x.pt")], "a dataset is saved as a .npz file"),
    "train-policy over a surrogate": (lambda t: ["train-policy", "--name", "augmented", "--out",
                                                 _file(t, "s.pt", (ROOT / artefacts.SURROGATE).read_bytes())],
                                      "s.pt: holds a surrogate, and this command writes a policy"),
    "train-surrogate over a damaged file": (lambda t: ["train-surrogate", "--out", _file(t, "s.pt", b"junk")],
                                            "s.pt: holds a file tdcr_lite does not read"),
    "--paper with --kind mlp": (lambda t: ["train-surrogate", "--paper", "--kind", "mlp", "--out", str(t / "s.pt")],
                                "--paper trains the paper's 3 x 1024 GRU"),
    "a policy through the MLP": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--surrogate",
                                            str(ROOT / artefacts.MLP)],
                                 "trained through a surrogate of kind gru, hidden 128, layers 2; "),
    "the MLP's policy through the GRU": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--policy",
                                                    str(ROOT / artefacts.CHECKPOINTS["augmented_memoryless"]),
                                                    "--surrogate", str(ROOT / artefacts.SURROGATE)],
                                         "trained through a surrogate of kind mlp"),
    "a policy with Jacobian options": (lambda t: ["track", "--letter", "O", "--controller", "policy", "--mode",
                                                  "feedback", "--damping", "0.2"],
                                       "--mode, --damping do not apply to --controller policy"),
    "a Jacobian with a policy file": (lambda t: ["track", "--letter", "O", "--policy", str(POLICY)],
                                      "--policy does not apply to --controller jacobian"),
    "workers beside a scheduler": (lambda t: ["seeds", "--train", "--workers", "2", "--scheduler", "tcp://x:1",
                                              "--out", str(t)], "give one of them"),
    "workers 0 beside a scheduler": (lambda t: ["reproduce", "--retrain", "--workers", "0", "--scheduler",
                                                "tcp://x:1", "--out", str(t)], "give one of them"),
    "scheduler port 99999": (lambda t: ["reproduce", "--retrain", "--scheduler", "tcp://localhost:99999", "--out",
                                        str(t)], "--scheduler: expected a scheduler address"),
    "scheduler without a port": (lambda t: ["diversity", "--train", "--scheduler", "localhost", "--out", str(t)],
                                 "--scheduler: expected a scheduler address"),
}


def _rotated(angle: float) -> np.ndarray:
    poses = trajectories.letter("O", 58.0).poses.copy()
    poses[10:, 3:] = [angle, 0.0, 0.0]
    return poses


def _jumped(mm: float) -> np.ndarray:
    poses = trajectories.letter("O", 58.0).poses.copy()
    poses[20:, 0] += mm
    return poses


def _exit_code(argv) -> int:
    """`tdcr-lite argv`'s exit code: returned, or raised by argparse."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_input_gets_one_line_naming_it_and_changes_nothing(case, tmp_path, capsys):
    argv, expected = CASES[case]
    argv = argv(tmp_path)
    before = _tracked()
    assert _exit_code(argv) == 2, case
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, (case, err)
    assert expected in lines[0], (case, lines[0])
    assert _tracked() == before, case
    assert not list(tmp_path.rglob(".*.tmp")), case


def test_tdcr_threads_from_the_environment_is_checked(monkeypatch, capsys):
    for text in ("abc", "0"):
        monkeypatch.setenv("TDCR_THREADS", text)
        assert main(["info", str(ROOT / artefacts.DATASET)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "TDCR_THREADS" in err, err


def test_a_second_writer_of_one_output_is_refused_and_stale_temporary_files_go(tmp_path):
    from tdcr_lite.atomic import OutputBusy, exclusive

    out = tmp_path / "policy.pt"
    stale = [tmp_path / ".policy.pt.abc123.tmp", tmp_path / ".policy.last.pt.def456.tmp"]
    for s in stale:
        s.write_bytes(b"half a checkpoint")
    with exclusive(out):
        assert not any(s.exists() for s in stale)  # a killed writer's leftovers
        with pytest.raises(OutputBusy, match="policy.pt: another process is writing it"):
            with exclusive(out):
                pass
    with exclusive(out):  # released: the next writer gets it
        pass
    assert not list(tmp_path.glob(".*")), list(tmp_path.glob(".*"))  # no lock file left


def _variants(tmp: Path, good: Path) -> dict:
    """Damaged versions of a valid input file: {variant: path}."""
    import pickle

    raw = good.read_bytes() if good.is_file() else b""
    out = {"missing": tmp / f"missing{good.suffix}", "a folder": tmp / f"folder{good.suffix}"}
    (tmp / f"folder{good.suffix}").mkdir()
    for name, content in (("empty", b""), ("truncated", raw[: len(raw) // 2]), ("random bytes", bytes(range(256)) * 8),
                          ("a pickle payload", pickle.dumps({"format": "x", "run": print})),
                          ("JSON of another shape", b'[1, 2, "three"]')):
        path = tmp / f"{name.replace(' ', '_')}{good.suffix}"
        path.write_bytes(content)
        out[name] = path
    return out


SLOTS = {  # the file arguments of every command: (argv with {} for the file, the valid file it stands for)
    "info PATH": (["info", "{}"], artefacts.DATASET),
    "train-surrogate --data": (["train-surrogate", "--data", "{}", "--out", "{tmp}/s.pt"], artefacts.DATASET),
    "train-policy --data": (["train-policy", "--name", "augmented", "--data", "{}", "--out", "{tmp}/p.pt"],
                            artefacts.DATASET),
    "reproduce --data": (["reproduce", "--data", "{}", "--out", "{tmp}/figs"], artefacts.DATASET),
    "track --reference": (["track", "--reference", "{}"], "data_sample/reference_O_38mm_s.csv"),
    "track --policy": (["track", "--letter", "O", "--controller", "policy", "--policy", "{}"],
                       artefacts.CHECKPOINTS["augmented"]),
    "track --surrogate": (["track", "--letter", "O", "--controller", "policy", "--surrogate", "{}"], artefacts.SURROGATE),
    "track --sweep": (["track", "--letter", "O", "--sweep", "{}"], artefacts.JACOBIAN_SWEEP),
    "setpoint-hold --sweep": (["setpoint-hold", "--out", "{tmp}/o", "--sweep", "{}"], artefacts.JACOBIAN_SWEEP),
}
VARIANTS = ("missing", "a folder", "empty", "truncated", "random bytes", "a pickle payload", "JSON of another shape")


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("slot", sorted(SLOTS))
def test_every_file_argument_refuses_a_damaged_file_in_one_line(slot, variant, tmp_path, capsys):
    """Each file a command reads, missing, a folder, empty, truncated, random, a pickle or JSON of another shape:
    exit 2, one line naming the file, nothing run, nothing written."""
    argv, good = SLOTS[slot]
    path = _variants(tmp_path, ROOT / good)[variant]
    argv = [a.replace("{}", str(path)).replace("{tmp}", str(tmp_path)) for a in argv]
    before = _tracked()
    assert _exit_code(argv) == 2, (slot, variant)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, (slot, variant, err)
    assert path.name in lines[0], (slot, variant, lines[0])
    assert _tracked() == before
    assert not (tmp_path / "figs").exists() and not (tmp_path / "s.pt").exists() and not (tmp_path / "p.pt").exists()


def test_a_folder_of_outputs_is_held_for_one_main_job(tmp_path):
    from tdcr_lite.atomic import OutputBusy, exclusive

    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / ".table1.json.x1.tmp").write_text("{")  # a killed main job's half-written file
    (figures / "table1.json").write_text("{}")
    with exclusive(figures, folder=True):
        assert not (figures / ".table1.json.x1.tmp").exists() and (figures / "table1.json").exists()
        with pytest.raises(OutputBusy, match="another process is writing it"):
            with exclusive(figures, folder=True):
                pass
    assert sorted(p.name for p in figures.iterdir()) == ["table1.json"]


@pytest.mark.parametrize("text", ["off", "n", "yes", "true", "2"])
def test_an_on_off_switch_accepts_its_documented_values_only(text, monkeypatch):
    from tdcr_lite.runtime import fast_mode, switch

    for value, on in (("1", True), ("0", False), ("", False)):
        monkeypatch.setenv("TDCR_FAST", value)
        assert fast_mode() is on
    monkeypatch.delenv("TDCR_FAST")
    assert fast_mode() is False
    monkeypatch.setenv("TDCR_FAST", text)
    with pytest.raises(ValueError, match=f"TDCR_FAST='{text}': expected 1 .on. or 0 .off."):
        fast_mode()
    monkeypatch.setenv("TDCR_SOLUTIONS", text)
    with pytest.raises(ValueError, match="TDCR_SOLUTIONS"):
        switch("TDCR_SOLUTIONS")


def test_the_solutions_are_found_from_any_folder(tmp_path, monkeypatch):
    """TDCR_SOLUTIONS=1 outside notebooks/: the course's own solutions, or one line naming what is missing."""
    from tdcr_lite.course.exercises import solution_or

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TDCR_SOLUTIONS", "1")

    def action_constraint():
        raise AssertionError("the student's stub, not the solution")

    assert solution_or(action_constraint) is not action_constraint

    def no_such_exercise():
        pass

    with pytest.raises(FileNotFoundError, match="TDCR_SOLUTIONS=1: no reference solution .*no_such_exercise"):
        solution_or(no_such_exercise)


def test_a_browser_that_does_not_exist_is_a_reason_not_a_traceback(monkeypatch):
    import test_browser

    monkeypatch.setattr(test_browser, "CHROMIUM", "/nonexistent/chrome")
    reason = test_browser._missing()
    assert reason is not None and "/nonexistent/chrome" in reason and "\n" not in reason


def test_an_unwritable_output_folder_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """A folder this user may not write to (root may write anywhere, so its permission is what os.access says)."""
    import os

    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda path, mode, **kw: Path(path) != locked and real(path, mode, **kw))
    for argv in (["calibrate", "--out", str(locked)], ["track", "--letter", "O", "--out", str(locked / "t.npy")],
                 ["reproduce", "--out", str(locked / "figures")]):
        assert _exit_code(argv) == 2, argv
        line = capsys.readouterr().err.strip()
        assert "\n" not in line and f"{locked} is not writable by this user" in line, line
    assert list(locked.iterdir()) == []


def test_a_dataset_this_user_may_not_read_is_named_as_such(tmp_path, capsys, monkeypatch):
    """Not "truncated": its permissions (simulated, as root may read anything)."""
    import os

    path = Path(_dataset(tmp_path, "mine.npz"))
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != path and real(p, mode, **kw))
    assert _exit_code(["info", str(path)]) == 2
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and "mine.npz: not readable by this user" in line, line
