"""The oracle plans through exact copies of the true robot: a floor that every controller is measured against."""
import pytest
import torch

from tdcr_lite import trajectories
from tdcr_lite.evaluation import track, track_many
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.paper.training import shipped_controller, shipped_surrogate

from studies.mpc import MPPIConfig
from studies.oracle import OracleController

SMALL = MPPIConfig(samples=16)  # fewer samples than the floor's, still ahead of every controller


@pytest.fixture(scope="module")
def short():
    ref = trajectories.letter("O", 38.0)
    return trajectories.Reference("O[:80]", 38.0, ref.poses[:80], ref.config[:80])


def test_the_oracle_beats_every_table_i_controller_on_a_short_reference(short):
    oracle = track(OracleController(SMALL), short, settle_s=1.0)
    model = shipped_surrogate()
    others = {name: track(shipped_controller(name, model), short, settle_s=1.0) for name in ("augmented", "non_augmented")}
    for mode, gain, damping in (("hybrid", 2.0, 0.1), ("feedback", 10.0, 0.3), ("feedforward", 0.0, 0.1)):
        others[mode] = track(JacobianController(JacobianConfig(mode, gain, damping)), short, settle_s=1.0)
    for name, r in others.items():
        assert oracle.position_mm < r.position_mm, (name, oracle.position_mm, r.position_mm)


def test_the_oracle_refuses_to_act_without_the_true_robot(short):
    obs = torch.zeros(1, 24, dtype=torch.float64)
    with pytest.raises(RuntimeError, match="acts on the true robot's state"):
        OracleController(SMALL).act(obs, torch.as_tensor(short.poses), 0)
    assert OracleController.privileged


def test_a_batch_of_oracle_runs_plans_each_run_through_its_own_copies(short):
    """Runs of different lengths in one batch (the ended one dropped): each beats the Jacobian by far."""
    refs = [short, trajectories.Reference("line[:60]", 58.0, trajectories.letter("line", 58.0).poses[:60],
                                          trajectories.letter("line", 58.0).config[:60])]
    batched = track_many(OracleController(SMALL), refs, settle_s=1.0)
    assert [r.steps for r in batched] == [79, 59]
    jac = track_many(JacobianController(JacobianConfig("feedback", 10.0, 0.3)), refs, settle_s=1.0)
    assert all(o.position_mm < 0.8 * j.position_mm for o, j in zip(batched, jac))


def test_the_tuning_runs_only_the_candidates_not_stored_with_their_settings(tmp_path, monkeypatch):
    """`tune(reuse=True)` keeps a stored row whose settings are the candidate's and runs the others; the lowest
    error wins (the closed loop replaced by made-up errors)."""
    import json

    from studies import oracle_floor
    from tdcr_lite.paper import artefacts

    ran = []

    def fake(cfg, refs, model=None):
        ran.append(cfg)
        err = 1.0 if cfg.iterations == 2 else 50.0
        return {"summary": {"average": {"position_mm": err, "orientation_deg": 1.0}}, "seconds": 0.0}

    monkeypatch.setattr(oracle_floor, "run", fake)
    tuning = json.loads((artefacts.path(artefacts.FIGURES) / "oracle_tuning.json").read_text())
    for name in ("sigma1.5_T0.1", "sigma3_T0.1_2iterations"):  # as if these two were never tried
        del tuning["rows"][name]
    (tmp_path / "oracle_tuning.json").write_text(json.dumps(tuning))
    stored = tuning["rows"]
    assert all(oracle_floor.same_settings(stored[n], oracle_floor.CANDIDATES[n]) for n in stored)  # as rounded
    report = oracle_floor.tune(tmp_path, reuse=True)
    fresh = [n for n in oracle_floor.CANDIDATES if n not in stored]
    assert ran == [oracle_floor.CANDIDATES[n] for n in fresh]
    assert all(report["rows"][n] == stored[n] for n in stored if n in oracle_floor.CANDIDATES)
    assert report["best"] == "sigma3_T0.1_2iterations"  # 1 mm, below every stored row
    oracle_floor.tune(tmp_path, reuse=False)
    assert len(ran) == len(fresh) + len(oracle_floor.CANDIDATES)  # without reuse: every candidate again
