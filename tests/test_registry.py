"""The registry names every policy checkpoint by its configurations, and every shipped file is what its name says."""
import json
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from tdcr_lite.paper import artefacts, config, registry, sweeps
from tdcr_lite.paper.training import entry

from studies import checkpoints, seeds
from tdcr_lite.policy import load_policy


def test_the_key_changes_with_every_part_and_nothing_else():
    pcfg, tcfg = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
    k = registry.key(pcfg, tcfg)
    assert k == registry.key(replace(pcfg), replace(tcfg)) and len(k) == registry.KEY_LENGTH
    others = {registry.key(pcfg, replace(tcfg, seed=1)), registry.key(replace(pcfg, lookahead=49), tcfg),
              registry.key(pcfg, replace(tcfg, augmentation=replace(tcfg.augmentation, mask_probability=0.6))),
              registry.key(pcfg, tcfg, "mlp"), registry.key(pcfg, replace(tcfg, action_weight=0.0011110001))}
    assert k not in others and len(others) == 5
    with pytest.raises(ValueError, match="surrogate is a label"):
        registry.key(pcfg, tcfg, None)


def test_shipped_names_are_aliases_and_other_configurations_get_a_content_name(tmp_path):
    for name, (path, pcfg, tcfg, _) in {n: entry(n) for n in config.SHIPPED}.items():
        assert registry.checkpoint(pcfg, tcfg) == path, name
    for name, (path, pcfg, tcfg, kind) in {n: entry(n) for n in config.ABLATION}.items():
        assert registry.checkpoint(pcfg, tcfg, kind, tmp_path) == path, name
    pcfg, tcfg = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
    new = replace(tcfg, seed=12345)
    k = registry.key(pcfg, new)
    assert registry.checkpoint(pcfg, new) == f"{artefacts.POLICY_DIR}/policy_{k}.pt"
    assert registry.checkpoint(pcfg, new, "gru", tmp_path) == str(tmp_path / f"policy_{k}.pt")
    # a configuration that is shipped in POLICY_DIR is found there whatever folder is asked for
    np250 = sweeps.sweep_configs()["np250"]
    assert registry.checkpoint(np250[1], np250[2], "gru", tmp_path) == np250[0]


def test_two_shipped_names_of_one_configuration_are_refused(monkeypatch):
    monkeypatch.setattr(config, "ABLATION", dict(config.ABLATION, twin=config.ABLATION["augmented_seed1"]))
    monkeypatch.setattr(artefacts, "CHECKPOINTS", dict(artefacts.CHECKPOINTS, twin="data_sample/x.pt"))
    with pytest.raises(ValueError, match="same configuration as"):
        registry.aliases()


def _declared() -> dict:
    """{path: (PolicyConfig, PolicyTrainConfig, surrogate label)} of every policy the package and the studies track
    outside the aliases."""
    named = set(registry.aliases().values())
    out = {path: (p, t, "gru") for path, p, t in sweeps.sweep_configs().values() if path not in named}
    out.update({path: (p, t, kind) for (arm, seed), (path, p, t, kind) in seeds.checkpoints().items()
                if path not in named and seeds.ARMS[arm].ships(seed)})
    return out


@pytest.mark.parametrize("folder", [artefacts.POLICY_DIR, checkpoints.CHECKPOINTS])
def test_every_file_of_a_policy_folder_is_a_declared_policy_and_holds_what_its_name_says(folder):
    """No orphan (a file no configuration names, e.g. after a configuration changed) and no missing file; each
    file's stored configurations are the ones its name was derived from. data_sample/policies holds the sweeps'
    policies only; the seed study's others are the studies' own."""
    declared = {p: v for p, v in _declared().items() if Path(p).parent.as_posix() == folder}
    files = {f"{folder}/{p.name}" for p in artefacts.path(folder).glob("*.pt") if not p.name.endswith(".last.pt")}
    assert files == set(declared)
    sweep_files = {path for path, *_ in sweeps.sweep_configs().values()}
    assert (folder == artefacts.POLICY_DIR) == (set(declared) <= sweep_files)
    for path, (pcfg, tcfg, kind) in declared.items():
        _, payload = load_policy(artefacts.path(path))
        stored = payload["meta"]["configs"]
        assert stored["policy"] == asdict(pcfg) and stored["train"] == json.loads(json.dumps(asdict(tcfg))), path
        assert Path(path).stem == f"{registry.PREFIX}{registry.key(pcfg, tcfg, kind)}"


def test_the_memoryless_ablation_seeds_are_tracked_too():
    assert {kind for *_, kind in _declared().values()} == {"gru", "mlp"}


def test_every_alias_file_holds_its_configuration():
    for name, (path, pcfg, tcfg, _) in {n: entry(n) for n in (*config.SHIPPED, *config.ABLATION)}.items():
        stored = load_policy(artefacts.path(path))[1]["meta"]["configs"]
        assert stored["policy"] == asdict(pcfg) and stored["train"] == json.loads(json.dumps(asdict(tcfg))), name


@pytest.mark.parametrize("folder, limit_mb", [("data_sample", artefacts.SHIPPED_DATA_LIMIT_MB),
                                             (checkpoints.CHECKPOINTS, checkpoints.TRACKED_LIMIT_MB)])
def test_the_tracked_data_stay_within_their_size_limit(folder, limit_mb):
    """Every file git tracks under data_sample/ (what the course and the main job load) and under the studies'
    checkpoint folder, each at most its limit."""
    import shutil
    import subprocess

    if shutil.which("git") is None or not (artefacts.REPO / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    listed = subprocess.run(["git", "ls-files", "-z", folder], cwd=artefacts.REPO, capture_output=True,
                            check=True).stdout.decode().split("\0")
    total = sum((artefacts.REPO / f).stat().st_size for f in listed if f and (artefacts.REPO / f).exists())
    assert 0 < total <= limit_mb * 1e6, f"{folder} tracks {total / 1e6:.2f} MB"
