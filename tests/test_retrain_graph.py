"""The retrain as a task graph (`paper.retrain`): the order it runs in, and a tiny graph on a local Dask cluster of
two workers writing the checkpoints that the same graph writes run here, one task after another."""
from pathlib import Path

import pytest

from tdcr_lite import checkpoint, surrogate
from tdcr_lite.collect import CollectionConfig
from tdcr_lite.paper import retrain
from tdcr_lite.policy import PolicyConfig
from tdcr_lite.surrogate import SurrogateConfig
from tdcr_lite.policy import load_policy
from tdcr_lite.train_policy import PolicyTrainConfig, last_path
from tdcr_lite.train_surrogate import SurrogateTrainConfig
from studies.policy_stack import stack_graph

COLLECTION = CollectionConfig(n_sessions=6, duration_s=3.0, seed=6)
SURROGATE_TRAIN = SurrogateTrainConfig(iterations=4, batch_size=4, warmup_steps=5, rollout_steps=5, val_every=2,
                                       val_windows=4, checkpoint_every=2)
PCFG = PolicyConfig(hidden=16, layers=1, lookahead=4, state_dim=8)
TCFG = PolicyTrainConfig(iterations=4, batch_size=3, warmup_steps=5, horizon_steps=6, val_every=2, val_windows=4,
                         checkpoint_every=2)


def tiny_graph(folder: Path) -> dict:
    """Data, one surrogate, and three policies: two seeds of one configuration (one stack) and another one."""
    policies = {"a_seed0": (folder / "a0.pt", PCFG, TCFG, "gru"),
                "a_seed1": (folder / "a1.pt", PCFG, PolicyTrainConfig(**{**TCFG.__dict__, "seed": 1}), "gru"),
                "b": (folder / "b.pt", PCFG, PolicyTrainConfig(**{**TCFG.__dict__, "lr": 3e-3}), "gru")}
    surrogates = {"gru": (folder / "gru.pt", SurrogateConfig(hidden=8, head_hidden=8))}
    return stack_graph(folder / "data.npz", policies=policies, surrogates=surrogates, surrogate_train=SURROGATE_TRAIN,
                       collection=COLLECTION)


def digests(folder: Path) -> dict:
    out = {"gru": checkpoint.state_digest(surrogate.load(folder / "gru.pt")[0].state_dict())}
    for name in ("a0", "a1", "b"):
        out[name] = checkpoint.state_digest(load_policy(folder / f"{name}.pt")[0].state_dict())
    return out


def test_the_graph_orders_every_task_after_what_it_waits_for_and_refuses_a_cycle(tmp_path):
    graph = tiny_graph(tmp_path)
    keys = retrain.order(graph)
    assert keys[0] == "data" and keys[1] == "surrogate-gru"
    assert {k for k in keys if k.startswith(retrain.POLICY_PREFIX)} == {"policy-a_seed0+a_seed1", "policy-b"}
    for key in keys:
        assert all(keys.index(dep) < keys.index(key) for dep in graph[key].after)
    loop = {"x": retrain.Task(print, after=("y",)), "y": retrain.Task(print, after=("x",))}
    with pytest.raises(ValueError, match="a cycle through x -> y -> x"):
        retrain.order(loop)
    with pytest.raises(ValueError, match="'x' waits for 'z', which is not a task"):
        retrain.order({"x": retrain.Task(print, after=("z",))})


def test_the_shipped_retrain_graph_trains_every_shipped_model_once_then_evaluates(tmp_path):
    graph = retrain.retrain_graph(out_dir=tmp_path)
    policies = {name for key in graph if key.startswith(retrain.POLICY_PREFIX) for name in graph[key].args[1]}
    paths = [str(path) for key in graph if key.startswith(retrain.POLICY_PREFIX)
             for path, *_ in graph[key].args[1].values()]
    assert len(paths) == len(set(paths)) == len(policies) == 19  # 5 shipped, 6 ablation, 8 sweep policies
    assert set(graph["evaluation"].after) == {k for k in graph if k not in ("data", "evaluation")}


def test_a_tiny_graph_on_a_local_cluster_writes_what_it_writes_here_and_a_rerun_trains_nothing(tmp_path):
    pytest.importorskip("distributed")
    here, there = tmp_path / "here", tmp_path / "cluster"
    here.mkdir(), there.mkdir()
    retrain.run(tiny_graph(here))
    with retrain.local_client(2) as client:
        results = retrain.run(tiny_graph(there), client)
        assert results["policy-a_seed0+a_seed1"]["policies"]["a_seed1"]["iterations"] == TCFG.iterations
        assert digests(there) == digests(here)
        states = {p: p.read_bytes() for p in sorted(there.glob("*.last.pt"))}
        assert len(states) == 4 and last_path(there / "b.pt") in states
        retrain.run(tiny_graph(there), client)  # everything is finished: nothing trains
        assert {p: p.read_bytes() for p in sorted(there.glob("*.last.pt"))} == states
    assert digests(there) == digests(here)
