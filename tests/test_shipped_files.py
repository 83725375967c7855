"""No ordinary command rewrites a shipped file, and a killed main job stops whole.

Every command runs in a throwaway copy of this checkout (its own git repository), as a new user would type it:
with its defaults, with the options that change what it writes, and with typical typos. After each one
`git status --porcelain` must be empty, except where the command's job is to regenerate the file it wrote
(`calibrate`: the same bytes when their numbers repeat). The commands that would train or
evaluate for minutes are run with the options that must stop them before any work.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = [  # (case, argv, expected exit code, text the one error line must hold; None: success, no check)
    ("make-data with fewer sessions", ["make-data", "--sessions", "2", "--duration", "1"], 2,
     "data_sample/tdcr_sample.npz: a shipped file, and --sessions, --duration change what it would hold"),
    ("make-data with another seed", ["make-data", "--seed", "1"], 2, "--seed changes what it would hold"),
    ("make-data over a policy", ["make-data", "--out", "data_sample/policy_augmented.pt"], 2,
     "a dataset is saved as a .npz file"),
    ("train-surrogate for 1 iteration", ["train-surrogate", "--iterations", "1"], 2,
     "data_sample/surrogate_tiny.pt: a shipped file, and --iterations changes"),
    ("train-surrogate's MLP goes to the MLP's file", ["train-surrogate", "--kind", "mlp", "--iterations", "1"], 2,
     "data_sample/mlp_tiny.pt: a shipped file"),
    ("train-surrogate over a policy", ["train-surrogate", "--out", "data_sample/policy_augmented.pt"], 2,
     "holds a policy, and this command writes a surrogate"),
    ("train-surrogate on a dataset typo", ["train-surrogate", "--data", "data_sample/tdcr_smaple.npz",
                                           "--out", "build/s.pt"], 2, "tdcr_smaple.npz"),
    ("train-policy over the surrogate", ["train-policy", "--name", "augmented", "--out",
                                         "data_sample/surrogate_tiny.pt"], 2, "holds a surrogate"),
    ("train-policy over another shipped policy", ["train-policy", "--name", "augmented", "--out",
                                                  "data_sample/policy_non_augmented.pt"], 2,
     "a shipped file this command does not regenerate"),
    ("train-policy on other data", ["train-policy", "--name", "augmented", "--data", "build/other.npz"], 2,
     "--data changes what it would hold"),
    ("train-policy with an override", ["train-policy", "--name", "augmented", "--iterations", "5"], 2,
     "name the checkpoint to write with --out"),
    ("track's tip path over the dataset", ["track", "--letter", "O", "--out", "data_sample/tdcr_sample.npz"], 2,
     "a tip path is saved as a .npy file"),
    ("track's tip path over a stored figure", ["track", "--letter", "O", "--out", "figures/table1.json"], 2,
     "a tip path is saved as a .npy file"),
    ("track a letter typo", ["track", "--letter", "Q"], 2, "--letter"),
    ("track the policy through the MLP", ["track", "--letter", "O", "--controller", "policy", "--surrogate",
                                          "data_sample/mlp_tiny.pt"], 2, "trained through a surrogate of kind gru"),
    ("track the policy with a gain", ["track", "--letter", "O", "--controller", "policy", "--gain", "3"], 2,
     "--gain does not apply to --controller policy"),
    ("track with its defaults", ["track", "--letter", "O"], 0, None),
    ("reproduce on a dataset typo", ["reproduce", "--data", "data_sample/tdcr_smaple.npz"], 2,
     "tdcr_smaple.npz: dataset file not found"),
    ("reproduce with --workers 0 and a scheduler", ["reproduce", "--retrain", "--workers", "0", "--scheduler",
                                                    "tcp://127.0.0.1:1"], 2, "give one of them"),
    ("reproduce with port 99999", ["reproduce", "--retrain", "--scheduler", "tcp://127.0.0.1:99999"], 2,
     "a port from 1 to 65535"),
    ("reproduce with a scheduler nobody runs", ["reproduce", "--retrain", "--scheduler", "tcp://127.0.0.1:1"], 2,
     "no Dask scheduler answered within"),
    ("jacobian-sweep into the dataset", ["jacobian-sweep", "--out", "data_sample/tdcr_sample.npz"], 2, "is a file"),
    ("tune-policy on a dataset typo", ["tune-policy", "--what", "alpha", "--data", "data_sample/tdcr_smaple.npz"], 2,
     "tdcr_smaple.npz"),
    ("heldout into a folder typo", ["heldout", "--out", "figurs"], 2, "table1.json: stored file not found"),
    ("oracle into a folder typo", ["oracle", "--out", "figurs"], 2, "table1.json: stored file not found"),
    ("seeds on a dataset typo", ["seeds", "--data", "data_sample/tdcr_smaple.npz"], 2, "tdcr_smaple.npz"),
    ("seeds with workers, no training", ["seeds", "--workers", "2"], 2, "they need --train"),
    ("seed-tuning with a scheduler and workers", ["seed-tuning", "--train", "--workers", "1", "--scheduler",
                                                  "tcp://127.0.0.1:1"], 2, "give one of them"),
    ("diversity with a scheduler, no training", ["diversity", "--scheduler", "tcp://127.0.0.1:1"], 2,
     "they need --train"),
    ("info on the dataset", ["info", "data_sample/tdcr_sample.npz"], 0, None),
    ("docs --check", ["docs", "--check"], 0, None),
    ("calibrate (regenerates its files)", ["calibrate"], 0, None),
    ("TDCR_THREADS=0", ["info", "data_sample/tdcr_sample.npz"], 2, "TDCR_THREADS: expected an integer"),
]
ENV = {"TDCR_THREADS=0": {"TDCR_THREADS": "0"}}
DAMAGED = [  # (case, argv, stored file, what it is replaced with, text the one error line must hold)
    ("docs on a truncated oracle.json", ["docs"], "figures/oracle.json", b'{"runs": {"cho',
     "figures/oracle.json: not a readable JSON file"),
    ("docs on a seeds.json of another kind", ["docs"], "figures/seeds.json", b'{"rows": []}',
     "figures/seeds.json"),
    ("reproduce on a truncated oracle.json", ["reproduce"], "figures/oracle.json", b"{",
     "figures/oracle.json: not a readable JSON file"),
]
# the driver: runs each case in one interpreter that imports the copy's tdcr_lite; prints a JSON line per case
DRIVER = r"""
import contextlib, io, json, os, subprocess, sys
from pathlib import Path
import tdcr_lite
assert Path(tdcr_lite.__file__).resolve().is_relative_to(Path.cwd().resolve()), tdcr_lite.__file__
from tdcr_lite.cli import main
for case in json.loads(sys.stdin.read()):
    damaged = case.get("damage")
    if damaged:
        Path(damaged[0]).write_bytes(damaged[1].encode())
    saved = {k: os.environ.get(k) for k in case["env"]}
    os.environ.update(case["env"])
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(case["argv"])
        except SystemExit as exc:
            code = exc.code
    for k, v in saved.items():
        os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    status = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True).stdout.splitlines()
    if damaged:
        subprocess.run(["git", "checkout", "--", damaged[0]], check=True)
    print(json.dumps({"case": case["case"], "code": code, "err": err.getvalue(), "status": status}), flush=True)
"""


def copy_of_checkout(dest: Path) -> Path:
    """The working tree's files (tracked, and untracked ones git does not ignore) copied to dest, committed there
    as a repository of its own."""
    names = subprocess.run(["git", "ls-files", "-z", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for name in filter(None, names):
        source = ROOT / name
        if source.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            (dest / name).write_bytes(source.read_bytes())
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    for argv in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "copy"]):
        subprocess.run(git + argv, cwd=dest, check=True)
    return dest


@pytest.fixture(scope="module")
def copy(tmp_path_factory):
    return copy_of_checkout(tmp_path_factory.mktemp("checkout"))


def _env(copy: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("TDCR_")}
    return {**env, "PYTHONPATH": str(copy), "MPLBACKEND": "Agg"}


@pytest.fixture(scope="module")
def outcomes(copy):
    """{case: {"code", "err", "status"}} of every case, run in the copy."""
    cases = [{"case": c, "argv": a, "env": ENV.get(c, {})} for c, a, *_ in RUN]
    cases += [{"case": c, "argv": a, "env": {}, "damage": [f, b.decode()]} for c, a, f, b, _ in DAMAGED]
    done = subprocess.run([sys.executable, "-c", DRIVER], cwd=copy, env=_env(copy), input=json.dumps(cases),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return {r["case"]: r for r in map(json.loads, done.stdout.splitlines())}


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("case, argv, code, text", RUN, ids=[c for c, *_ in RUN])
def test_no_command_changes_the_checkout(case, argv, code, text, outcomes):
    got = outcomes[case]
    if code is not None:
        assert got["code"] == code, (case, got)
    if text is not None:
        assert text in _one_line(got["err"]), (case, got["err"])
    assert got["status"] == [], (case, got["status"])


@pytest.mark.parametrize("case, argv, stored, content, text", DAMAGED, ids=[c for c, *_ in DAMAGED])
def test_a_damaged_stored_file_is_named_before_any_work(case, argv, stored, content, text, outcomes):
    """The one line names the file; the only change to the checkout is the damage itself (no doc redrawn)."""
    got = outcomes[case]
    assert got["code"] == 2 and text in _one_line(got["err"]), (case, got)
    assert got["status"] == [f" M {stored}"], (case, got["status"])


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _group(pgid: int) -> list:
    """The process ids in process group pgid (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir() or sys.platform != "linux", reason="reads processes from /proc")
def test_a_killed_main_job_leaves_no_process_and_its_lock_is_taken_over(copy):
    """SIGKILL of `reproduce` once its second process runs: within a few seconds no process of the run is left;
    the next holder of figures/ takes the stale lock over with a one-line notice, and the checkout is clean."""
    job = subprocess.Popen([sys.executable, "-m", "tdcr_lite", "reproduce"], cwd=copy, env=_env(copy),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(_group(job.pid)) < 2 and time.monotonic() < deadline:  # the main job and its second process
            assert job.poll() is None, "the main job ended before its second process started"
            time.sleep(0.5)
        assert len(_group(job.pid)) >= 2, _group(job.pid)
        time.sleep(3)  # the worker is at work
        job.send_signal(signal.SIGKILL)
        job.wait(10)
        deadline = time.monotonic() + 10
        while _group_alive(job.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _group_alive(job.pid), f"left running: {_group(job.pid)}"
    finally:
        if _group_alive(job.pid):
            os.killpg(job.pid, signal.SIGKILL)
    assert (copy / "figures" / ".folder.lock").exists()  # the killed holder's
    take_over = ("from pathlib import Path; from tdcr_lite.atomic import exclusive\n"
                 "with exclusive(Path('figures'), folder=True): pass")
    done = subprocess.run([sys.executable, "-c", take_over], cwd=copy, env=_env(copy), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and f"process {job.pid} left behind" in _one_line(done.stderr), done.stderr
    assert not list((copy / "figures").glob(".*"))  # no lock, no half-written file
    status = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=copy, capture_output=True, text=True)
    assert [line for line in status.stdout.splitlines() if "figures" in line] == [], status.stdout
