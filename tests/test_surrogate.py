import dataclasses
import logging

import numpy as np
import pytest
import torch

from tdcr_lite import checkpoint, data, prediction, surrogate
from tdcr_lite.collect import CollectionConfig, collect
from tdcr_lite.surrogate import Surrogate, SurrogateConfig
from tdcr_lite.train_surrogate import SurrogateTrainConfig, train

SMALL = SurrogateConfig(hidden=16, layers=2, head_hidden=16, dropout=0.1)
QUICK = SurrogateTrainConfig(iterations=6, batch_size=4, warmup_steps=5, rollout_steps=6, val_every=3,
                             val_windows=8, checkpoint_every=3)


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=6, duration_s=4.0, seed=2)))


@pytest.fixture(scope="module")
def norm(tiny):
    return data.normalization(tiny, [0, 1, 2, 3])


@pytest.mark.parametrize("kind", ["gru", "mlp"])
def test_shapes(kind, norm):
    model = Surrogate(dataclasses.replace(SMALL, kind=kind), norm).eval()
    h = model.initial_state(5)
    assert h.shape == (5, 2 if kind == "gru" else 1, 16)
    obs, act = torch.randn(5, 24), torch.randn(5, 9)
    h1, o1 = model.step(h, obs, act)
    assert h1.shape == h.shape and o1.shape == (5, 24)
    preds, hT = model.rollout(h1, o1, torch.randn(5, 7, 9))
    assert preds.shape == (5, 7, 24) and hT.shape == h.shape
    assert model.predict(torch.randn(5, 4, 24), torch.randn(5, 3 + 7, 9)).shape == (5, 7, 24)


def test_zero_head_predicts_no_change(norm):
    model = Surrogate(SMALL, norm).eval()
    last = model.head[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.zeros_(last.bias)
    obs = torch.randn(3, 24) * 50
    _, nxt = model.step(model.initial_state(3), obs, torch.randn(3, 9))
    assert torch.equal(nxt, obs)  # the residual structure of eq. (1)


def test_filtering_uses_real_observations(norm):
    model = Surrogate(SMALL, norm).eval()
    obs, act = torch.randn(2, 10, 24), torch.randn(2, 10, 9)
    h = model.filter(obs, act)
    h_manual = model.initial_state(2)
    for t in range(10):
        h_manual = model.core(h_manual, obs[:, t], act[:, t])
    assert torch.allclose(h, h_manual)
    changed = obs.clone()
    changed[:, 3] += 1.0
    assert not torch.allclose(model.filter(changed, act), h)  # the state depends on the measured history


def test_checkpoint_round_trip_gives_identical_predictions(norm, tmp_path):
    model = Surrogate(SMALL, norm).eval()
    surrogate.save(tmp_path / "m.pt", model, meta={"note": "x"})
    back, payload = surrogate.load(tmp_path / "m.pt")
    obs, act = torch.randn(3, 6, 24), torch.randn(3, 15, 9)
    assert torch.equal(back.predict(obs, act), model.predict(obs, act))
    assert payload["meta"]["note"] == "x" and payload["normalization"]["sessions"] == [0, 1, 2, 3]


def test_corrupt_or_mismatched_checkpoints_give_clear_errors(norm, tmp_path):
    model = Surrogate(SMALL, norm)
    path = surrogate.save(tmp_path / "m.pt", model)
    with pytest.raises(checkpoint.CheckpointError, match="not found"):
        surrogate.load(tmp_path / "none.pt")
    raw = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(checkpoint.CheckpointError, match=r"cut\.pt: unreadable checkpoint"):
        surrogate.load(tmp_path / "cut.pt")
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["head.4.bias"] += 1.0
    torch.save(payload, tmp_path / "tampered.pt")
    with pytest.raises(checkpoint.CheckpointError, match=r"tampered\.pt: weights do not match"):
        surrogate.load(tmp_path / "tampered.pt")
    with pytest.raises(checkpoint.CheckpointError, match="expected"):
        surrogate.load(path, expected_config=dataclasses.replace(SMALL, hidden=32))
    payload = torch.load(path, weights_only=True)
    payload["format_version"] = 7
    torch.save(payload, tmp_path / "v7.pt")
    with pytest.raises(checkpoint.CheckpointError, match="format_version 7"):
        surrogate.load(tmp_path / "v7.pt")


def test_normalisation_comes_from_the_training_split_only(tiny, tmp_path):
    model, _ = train(tiny, SMALL, QUICK, tmp_path / "m.pt", progress=False)
    split = data.split_sessions(tiny.session_ids, seed=QUICK.split_seed)
    expected = data.normalization(tiny, split["train"])
    assert model.normalization_sessions == split["train"]
    np.testing.assert_allclose(model.obs_mean.numpy(), expected.obs_mean, rtol=1e-6)
    assert not set(split["train"]) & (set(split["val"]) | set(split["test"]))


def test_resuming_continues_the_same_run(tiny, tmp_path, caplog):
    straight, hist_a = train(tiny, SMALL, QUICK, tmp_path / "a.pt", progress=False)
    train(tiny, SMALL, QUICK, tmp_path / "b.pt", stop_after=4, progress=False)  # "interrupted"
    with caplog.at_level(logging.INFO, logger="tdcr_lite.train_surrogate"):
        resumed, hist_b = train(tiny, SMALL, QUICK, tmp_path / "b.pt", progress=False)
    assert [r.getMessage() for r in caplog.records] == [f"resuming {tmp_path / 'b.pt'} at iteration 4"]
    assert hist_b["train_loss"] == hist_a["train_loss"] and hist_b["val_loss"] == hist_a["val_loss"]
    for (k, a), b in zip(straight.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(a, b), k


def test_resume_refuses_another_configuration(tiny, tmp_path):
    train(tiny, SMALL, QUICK, tmp_path / "m.pt", progress=False)
    with pytest.raises(checkpoint.CheckpointError, match="another model or training configuration"):
        train(tiny, dataclasses.replace(SMALL, hidden=8), QUICK, tmp_path / "m.pt", progress=False)


def test_resume_refuses_a_state_trained_on_another_dataset(tiny, tmp_path):
    train(tiny, SMALL, QUICK, tmp_path / "m.pt", progress=False)
    other = dataclasses.replace(tiny, obs=tiny.obs + np.float32(0.5))
    assert other.fingerprint() != tiny.fingerprint() and tiny.fingerprint() == dataclasses.replace(tiny).fingerprint()
    with pytest.raises(checkpoint.CheckpointError, match="m.last.pt: was trained on another dataset"):
        train(other, SMALL, QUICK, tmp_path / "m.pt", progress=False)


def test_nominal_baseline_is_exact_on_the_ideal_robot():
    """Driven through the nominal model itself, the nominal baseline predicts the pose exactly."""
    base = prediction.NominalKinematics()
    nominal = base.model
    g = torch.Generator().manual_seed(0)
    act = torch.randn(2, 30, 9, generator=g, dtype=torch.float64) * 3
    from tdcr_lite.actions import constrain_action

    act = constrain_action(act)
    motors = torch.cumsum(act * 0.02, 1) + 5 * torch.tensor([1.0, -0.5, -0.5] * 3, dtype=torch.float64)
    poses = nominal.tip_pose(motors)
    obs = torch.cat([motors, act, poses], -1)
    pred = base.predict(obs[:, :1], act[:, 1:])
    pos, rot = prediction.pose_errors(pred, obs[:, 1:])
    assert pos.max() < 1e-9 and rot.max() < 1e-6


def test_zero_order_hold_and_horizon_errors(tiny):
    res = prediction.horizon_errors(prediction.ZeroOrderHold(), tiny, [4, 5], warmup=5, horizon=20, n_windows=10)
    assert len(res["position_mm"]) == 20 and res["windows"] == 10
    assert res["position_mm"][-1] > res["position_mm"][0]  # the robot moves away from where it was


def test_report_figures_and_tables_from_small_models(tiny, norm, tmp_path):
    from tdcr_lite.paper import surrogate_report

    models = {"GRU surrogate (eq. 1)": Surrogate(SMALL, norm).eval(),
              "memoryless MLP": Surrogate(dataclasses.replace(SMALL, kind="mlp"), norm).eval(),
              "nominal kinematics": prediction.NominalKinematics(), "zero-order hold": prediction.ZeroOrderHold()}
    result = surrogate_report.evaluate(tiny, models, n_windows=4, horizon=60, warmup=10, long_run_s=5.0)
    report = surrogate_report.write(result, tmp_path)
    rows = report["summary"]["models"]
    assert set(rows) == set(models) and all(np.isfinite(v) for r in rows.values() for v in r.values())
    ratio = rows["GRU surrogate (eq. 1)"]["position_mm_50"] / min(rows[n]["position_mm_50"] for n in list(models)[1:])
    assert report["summary"]["ratio_50_to_best_baseline"] == pytest.approx(ratio)
    # The training-session column exists for the learned models only, and comes from the training split.
    assert set(result["train_curves"]) == {"GRU surrogate (eq. 1)", "memoryless MLP"}
    assert all("train_position_mm_50" in rows[n] for n in result["train_curves"])
    assert "train_position_mm_50" not in rows["zero-order hold"]
    split = data.split_sessions(tiny.session_ids)
    again = prediction.horizon_errors(models["memoryless MLP"], tiny, split["train"], warmup=10, horizon=50, n_windows=4)
    assert rows["memoryless MLP"]["train_position_mm_50"] == pytest.approx(again["position_mm"][49])
    assert rows["memoryless MLP"]["train_position_mm_50"] != pytest.approx(rows["memoryless MLP"]["position_mm_50"])
    assert report["summary"]["ratio_50_training_sessions"] == pytest.approx(
        rows["GRU surrogate (eq. 1)"]["train_position_mm_50"] / rows["memoryless MLP"]["train_position_mm_50"])
    for name in ("surrogate_horizon.json", "surrogate_horizon.md", "surrogate_horizon.png", "surrogate_long_run.png"):
        assert (tmp_path / name).stat().st_size > 500
    assert len(result["long_run"]["zero-order hold"]["position_mm"]) == 5 * 50 - 10


def test_cli_trains_and_resumes(tmp_path, capsys):
    from tdcr_lite.cli import main

    data_path = tmp_path / "d.npz"
    assert main(["make-data", "--sessions", "6", "--duration", "4", "--out", str(data_path)]) == 0
    out = tmp_path / "s.pt"
    assert main(["train-surrogate", "--data", str(data_path), "--out", str(out), "--iterations", "2"]) == 0
    assert "2 iterations" in capsys.readouterr().out
    model, payload = surrogate.load(out)
    assert payload["meta"]["iteration"] == 2 and payload["meta"]["split"]["train"]
    assert main(["train-surrogate", "--data", str(data_path), "--out", str(out), "--iterations", "3"]) == 2
    assert "another model or training configuration" in capsys.readouterr().err


def test_paper_size_configuration_runs_the_same_code(norm):
    """The authors' 3 x 1024 surrogate and 4 x 1024 policy: one tiny BPTT step through the same code path."""
    from tdcr_lite import bptt
    from tdcr_lite.policy import Policy, PolicyConfig

    big = bptt.frozen(Surrogate(SurrogateConfig.paper(), norm))
    assert 16e6 < sum(p.numel() for p in big.parameters()) < 18e6
    policy = Policy(PolicyConfig.paper(state_dim=1024, lookahead=3), norm)
    window = bptt.Window(torch.randn(2, 3, 24), torch.randn(2, 2, 9), torch.randn(2, 4, 6))
    bptt.rollout(policy, big, window, n_steps=2).objective.backward()
    assert all(p.grad is not None for p in policy.parameters())

