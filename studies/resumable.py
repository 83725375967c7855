"""Evaluate trained policies once: what the studies' stages share to keep, and to resume, a policy's runs.

A study stores each policy's runs under its name with the weight digest of the checkpoint they were measured
from, {key: {"sha256": digest, **what the study measured}}. The runs are deterministic, so an entry whose digest
is still the checkpoint's is kept rather than run again; an interrupted stage leaves the entries it has in a
partial file beside its report and resumes from them.

    done = resume(out / PARTIAL, out / "report.json", reuse)
    evaluated = evaluate_each(specs, run, done, on_policy=lambda so_far: write_json(out / PARTIAL, so_far))
    ... write the report ...
    finish(out / PARTIAL)
"""
from __future__ import annotations

from pathlib import Path

from tdcr_lite.atomic import read_json
from tdcr_lite.policy import load_policy


def digest(path) -> str:
    """The weight digest (hex SHA-256 of the state_dict) that the policy checkpoint at path records; the load
    checks the weights against it, so a damaged file raises `checkpoint.CheckpointError` here."""
    return load_policy(path)[1]["sha256"]


def evaluate_each(specs: dict, run, done: dict | None = None, on_policy=None, keep=None,
                  out: dict | None = None) -> dict:
    """{key: {"sha256": the checkpoint's digest, **run(key, path)}} for each of specs {key: checkpoint path}, in
    specs' order. done: such a map from an earlier run; its entry for a key is kept as it is where its "sha256" is
    the checkpoint's digest and keep(key, entry) holds (keep None: always). on_policy(the result so far) after each
    key that ran, not after a kept one. out: the map to add to and return (default a new one): entries the caller
    has decided (stored runs standing in for a checkpoint that is not there) stay first and are part of what
    on_policy is given."""
    out = {} if out is None else out
    for key, path in specs.items():
        weights, stored = digest(path), (done or {}).get(key, {})
        if stored.get("sha256") == weights and (keep is None or keep(key, stored)):
            out[key] = stored
            continue
        out[key] = {"sha256": weights, **run(key, path)}
        if on_policy is not None:
            on_policy(out)  # after each new one: an interruption loses at most the policy it was running
    return out


def resume(partial: Path, report: Path, reuse: bool) -> dict:
    """The entries a stage may not need to run again, {key: {"sha256", ...}}: with reuse the stored report's
    "policies" (where report is there), and over them, the newer, an interrupted run's partial file (where it is
    there). `evaluate_each` keeps one only where its checkpoint's digest is unchanged."""
    done = {}
    if reuse and report.is_file():
        done.update(read_json(report).get("policies", {}))
    if partial.is_file():
        done.update(read_json(partial))
    return done


def finish(partial: Path) -> None:
    """Delete the partial file once the report it was kept for is written (not before: a stage interrupted while
    writing its report resumes from it)."""
    partial.unlink(missing_ok=True)
