"""What repeats on another CPU: a float32 training step stays within float32 rounding of the same step in float64
(which no CPU kernel path moves), on whatever kernels run it; `.ci/run` runs this file's checks again on torch's
portable kernels with MKL's reproducible mode. The stored numbers' own repeat checks are in test_stored_results.py."""
import numpy as np
import pytest
import torch

from tdcr_lite import bptt, data, surrogate
from tdcr_lite.atomic import STORED_DIGITS, rounded
from tdcr_lite.paper import config
from tdcr_lite.policy import Policy
from tdcr_lite.runtime import EVAL_DTYPE, for_evaluation
from tdcr_lite.train_policy import TRAINING_STEP_TOLERANCE, make_window


@pytest.mark.regenerates
def test_a_float32_training_step_is_the_float64_step_to_float32_rounding():
    """The first iteration of the shipped augmented training (its seed, window and initial weights): objective and
    gradient in float32 against the same step in float64."""
    _, pcfg, tcfg = config.SHIPPED["augmented"]
    ds = data.load(config.path(config.DATASET))
    split = data.split_sessions(ds.session_ids, seed=tcfg.split_seed)
    torch.manual_seed(tcfg.seed)
    policy = Policy(pcfg, data.normalization(ds, split["train"]))
    model = bptt.frozen(surrogate.load(config.path(config.SURROGATE))[0])
    rng = np.random.default_rng(tcfg.seed)
    starts = rng.choice(data.window_starts(ds, split["train"], tcfg.warmup_steps + tcfg.horizon_steps + pcfg.lookahead),
                        tcfg.batch_size)
    window = make_window(ds, starts, tcfg, pcfg.lookahead, pcfg.position_only, seed=int(rng.integers(2**31)))

    def step(pol, sur, win):
        objective = bptt.rollout(pol, sur, win, tcfg.horizon_steps, tcfg.weights()).objective
        grad = torch.cat([g.flatten() for g in torch.autograd.grad(objective, list(pol.parameters()))])
        return objective.item(), grad.double()

    j32, g32 = step(policy, model, window)
    exact = for_evaluation(policy).requires_grad_(True)
    j64, g64 = step(exact, for_evaluation(model), window.to(dtype=EVAL_DTYPE))
    assert abs(j32 - j64) <= TRAINING_STEP_TOLERANCE * abs(j64), (j32, j64)
    assert (g32 - g64).norm() <= TRAINING_STEP_TOLERANCE * g64.norm(), ((g32 - g64).norm() / g64.norm()).item()


def test_stored_floats_are_rounded_to_the_stated_digits():
    """What makes a stored file byte-identical across CPUs: floats at STORED_DIGITS significant digits."""
    x = {"a": [1 / 3, 2.0, float("nan")], "b": {"c": 123456.789012345, "d": 7, "e": "text"}}
    r = rounded(x)
    assert r["a"][0] == float(f"{1 / 3:.{STORED_DIGITS}g}") and r["a"][1] == 2.0 and np.isnan(r["a"][2])
    assert r["b"] == {"c": float(f"{123456.789012345:.{STORED_DIGITS}g}"), "d": 7, "e": "text"}
    assert rounded(1 / 3 + 1e-14) == rounded(1 / 3)  # a float64 rounding difference disappears


def test_a_figure_is_redrawn_only_when_the_numbers_it_shows_change(tmp_path):
    """PNG rendering is not bit-stable, the stored numbers are: a figure is written when its numbers file's bytes
    differ from those it was drawn from (their SHA-256 is in the PNG), or when it is missing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tdcr_lite.atomic import numbers_stamp, save_figure, stored_stamp, write_json

    numbers, png = tmp_path / "n.json", tmp_path / "f.png"
    write_json(numbers, {"error_mm": 1.0})
    first, second = plt.figure(), plt.figure()
    first.gca().plot([0, 1], [0, 1])
    second.gca().plot([0, 1], [1, 0])
    assert save_figure(first, png, numbers=numbers) and stored_stamp(png) == numbers_stamp(numbers)
    drawn = png.read_bytes()
    assert not save_figure(second, png, numbers=numbers) and png.read_bytes() == drawn  # the same numbers
    write_json(numbers, {"error_mm": 1.0 + 1e-14})  # below the stored precision: the same file
    assert not save_figure(second, png, numbers=numbers)
    write_json(numbers, {"error_mm": 2.0})
    assert save_figure(second, png, numbers=numbers) and png.read_bytes() != drawn
    png.unlink()
    assert save_figure(second, png, numbers=numbers) and png.is_file()
    plt.close("all")

