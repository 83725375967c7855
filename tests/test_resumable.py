"""studies.resumable: a policy's stored runs are kept while its checkpoint's digest is unchanged, and an
interrupted evaluation resumes from its partial file. Checkpoints are faked as text files holding their digest
(`fake_digests`), but for the test of `digest` itself."""
import json
from pathlib import Path

import pytest
import torch

from studies import resumable
from tdcr_lite.atomic import write_json
from tdcr_lite.paper import artefacts
from tdcr_lite.policy import load_policy, save_policy


def test_digest_is_the_weight_digest_the_checkpoint_records(tmp_path):
    policy, payload = load_policy(artefacts.path(artefacts.CHECKPOINTS["augmented"]))
    same = save_policy(tmp_path / "same.pt", policy)
    with torch.no_grad():
        next(policy.parameters()).add_(1.0)  # as if retrained
    other = save_policy(tmp_path / "other.pt", policy)
    assert resumable.digest(same) == payload["sha256"]
    assert resumable.digest(other) != payload["sha256"]


@pytest.fixture
def fake_digests(monkeypatch):
    """A checkpoint is a text file whose text is its digest."""
    monkeypatch.setattr(resumable, "digest", lambda path: Path(path).read_text())


def checkpoints(folder: Path, **digests) -> dict:
    """{key: path} of fake checkpoints, each file holding its digest."""
    for key, digest in digests.items():
        (folder / f"{key}.pt").write_text(digest)
    return {key: folder / f"{key}.pt" for key in digests}


class Runs:
    """A study's `run`: records the keys it ran; fails at the key `fail_at` (an interruption)."""

    def __init__(self, fail_at=None):
        self.calls, self.fail_at = [], fail_at

    def __call__(self, key, path):
        if key == self.fail_at:
            raise KeyboardInterrupt
        self.calls.append(key)
        return {"runs": [f"{key} run {len(self.calls)}"]}


def test_an_unchanged_digest_keeps_the_stored_entry_and_a_changed_one_runs_again(tmp_path, fake_digests):
    specs = checkpoints(tmp_path, a="A", b="B")
    run = Runs()
    first = resumable.evaluate_each(specs, run)
    assert run.calls == ["a", "b"]
    assert first == {"a": {"sha256": "A", "runs": ["a run 1"]}, "b": {"sha256": "B", "runs": ["b run 2"]}}
    assert [list(entry) for entry in first.values()] == [["sha256", "runs"]] * 2  # the stored files' key order
    assert resumable.evaluate_each(specs, run, done=first) == first and run.calls == ["a", "b"]  # nothing ran
    (tmp_path / "b.pt").write_text("B2")  # b retrained
    again = resumable.evaluate_each(specs, run, done=first)
    assert run.calls == ["a", "b", "b"]  # b alone ran again
    assert again == {"a": first["a"], "b": {"sha256": "B2", "runs": ["b run 3"]}}
    assert list(again) == ["a", "b"]  # specs' order, kept and new alike


def test_the_keep_predicate_can_run_an_unchanged_checkpoint_again(tmp_path, fake_digests):
    specs = checkpoints(tmp_path, a="A", b="B")
    done = {"a": {"sha256": "A", "runs": ["old"]}, "b": {"sha256": "B", "runs": ["old"]}}
    seen = []

    def keep(key, stored):
        seen.append((key, stored))
        return key != "b"  # say, b's stored runs lack a test set added since

    run = Runs()
    out = resumable.evaluate_each(specs, run, done, keep=keep)
    assert run.calls == ["b"] and out["a"] == done["a"] and out["b"]["runs"] == ["b run 1"]
    assert seen == [("a", done["a"]), ("b", done["b"])]
    (tmp_path / "a.pt").write_text("A2")
    seen.clear()
    resumable.evaluate_each(specs, run, done, keep=keep)
    assert [key for key, _ in seen] == ["b"]  # a changed digest runs again whatever keep says


def test_an_interrupted_evaluation_resumes_from_its_partial_file(tmp_path, fake_digests):
    specs = checkpoints(tmp_path, a="A", b="B", c="C")
    partial, report = tmp_path / "study.partial.json", tmp_path / "study.json"
    written = []

    def save(so_far):  # a stage's on_policy
        written.append(list(so_far))
        write_json(partial, so_far)

    with pytest.raises(KeyboardInterrupt):
        resumable.evaluate_each(specs, Runs(fail_at="b"), resumable.resume(partial, report, False), save)
    assert written == [["a"]]  # written after the first policy, before the second failed
    done = resumable.resume(partial, report, False)
    assert done == {"a": {"sha256": "A", "runs": ["a run 1"]}}
    run = Runs()
    out = resumable.evaluate_each(specs, run, done, save)
    assert run.calls == ["b", "c"]  # resumed: a was not run again
    assert written[1:] == [["a", "b"], ["a", "b", "c"]]  # after each new one, not after the kept a
    assert json.loads(partial.read_text()) == out
    write_json(report, {"policies": out})
    resumable.finish(partial)
    assert not partial.exists() and report.exists()
    resumable.finish(partial)  # nothing to delete: no error


def test_resume_reads_the_partial_file_over_the_stored_report_and_the_report_only_with_reuse(tmp_path):
    partial, report = tmp_path / "study.partial.json", tmp_path / "study.json"
    assert resumable.resume(partial, report, True) == {}  # neither file there
    write_json(report, {"command": "x", "policies": {"a": {"sha256": "A"}, "b": {"sha256": "B"}}})
    assert resumable.resume(partial, report, False) == {}
    write_json(partial, {"b": {"sha256": "B2"}})
    assert resumable.resume(partial, report, False) == {"b": {"sha256": "B2"}}
    assert resumable.resume(partial, report, True) == {"a": {"sha256": "A"}, "b": {"sha256": "B2"}}


def test_entries_given_in_out_stay_first_and_reach_on_policy(tmp_path, fake_digests):
    """out: stored runs a study lets stand for a checkpoint that is not there."""
    standing = {"gone": {"sha256": "G", "runs": ["stored"]}}
    written = []
    out = resumable.evaluate_each(checkpoints(tmp_path, a="A"), Runs(), out=standing,
                                  on_policy=lambda so_far: written.append(dict(so_far)))
    assert out is standing and list(out) == ["gone", "a"]
    assert written == [out]
