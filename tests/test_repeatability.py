"""What repeats on another CPU: a float32 training step stays within float32 rounding of the same step in float64
(which no CPU kernel path moves), on whatever kernels run it; `.ci/run` runs this file's checks again on torch's
portable kernels with MKL's reproducible mode. The stored numbers' own repeat checks are in test_stored_results.py."""
import numpy as np
import pytest
import torch

from tdcr_lite import bptt, data, surrogate
from tdcr_lite.atomic import STORED_DIGITS, rounded
from tdcr_lite.paper import artefacts, config
from tdcr_lite.policy import Policy
from tdcr_lite.runtime import EVAL_DTYPE, for_evaluation
from tdcr_lite.train_policy import TRAINING_STEP_TOLERANCE, make_window


@pytest.mark.regenerates
def test_a_float32_training_step_is_the_float64_step_to_float32_rounding():
    """The first iteration of the shipped augmented training (its seed, window and initial weights): objective and
    gradient in float32 against the same step in float64."""
    pcfg, tcfg = config.SHIPPED["augmented"].policy, config.SHIPPED["augmented"].train
    ds = data.load(artefacts.path(artefacts.DATASET))
    split = data.split_sessions(ds.session_ids, seed=tcfg.split_seed)
    torch.manual_seed(tcfg.seed)
    policy = Policy(pcfg, data.normalization(ds, split["train"]))
    model = bptt.frozen(surrogate.load(artefacts.path(artefacts.SURROGATE))[0])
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



def test_a_rerun_that_repeats_the_stored_numbers_keeps_the_stored_file(tmp_path):
    """A rerun on another CPU moves numbers by float64 rounding, which may flip a stored last digit: the stored
    file stays when every number repeats (`evaluation.repeats`), and is rewritten on any other change."""
    from tdcr_lite.atomic import read_json, write_json
    from tdcr_lite.evaluation import REPEAT_TOLERANCE_MM, stored_repeats

    path = tmp_path / "n.json"
    stored = {"rows": {"a": [1.234565, 2.0], "n": 3, "ok": True, "name": "x"}}
    assert write_json(path, stored, repeats=stored_repeats)
    before = path.read_bytes()
    flip = {"rows": {"a": [1.2345651, 2.0 + 1e-9], "n": 3, "ok": True, "name": "x"}}  # rounds to another digit
    assert read_json(path)["rows"]["a"][0] != float(f"{1.2345651:.{STORED_DIGITS}g}")
    assert not write_json(path, flip, repeats=stored_repeats) and path.read_bytes() == before
    for changed in ({"rows": {"a": [1.2345, 2.0], "n": 3, "ok": True, "name": "x"}},  # a number moved
                    {"rows": {"a": [1.234565, 2.0 + 10 * REPEAT_TOLERANCE_MM], "n": 3, "ok": True, "name": "x"}},
                    {"rows": {"a": [1.234565, 2.0], "n": 4, "ok": True, "name": "x"}},  # an integer
                    {"rows": {"a": [1.234565, 2.0], "n": 3, "ok": False, "name": "x"}},  # a verdict
                    {"rows": {"a": [1.234565, 2.0], "n": 3, "ok": True, "name": "y"}},  # a string
                    {"rows": {"a": [1.234565, 2.0, 3.0], "n": 3, "ok": True, "name": "x"}},  # the structure
                    {"rows": {"a": [1.234565, 2.0], "n": 3, "ok": True}}):
        write_json(path, stored, repeats=stored_repeats)
        assert write_json(path, changed, repeats=stored_repeats), changed
        assert read_json(path) == rounded(changed)
    write_json(path, stored, repeats=stored_repeats)
    kept = read_json(path)["rows"]["a"][0]
    grown = {"rows": {"a": [1.2345651, 2.5], "n": 3, "ok": True, "name": "x"}, "new": 4.0}  # a report gains a key
    assert write_json(path, grown, repeats=stored_repeats)  # the floats that repeat keep their stored bytes
    assert read_json(path) == {"rows": {"a": [kept, 2.5], "n": 3, "ok": True, "name": "x"}, "new": 4.0}
    assert kept != float(f"{1.2345651:.{STORED_DIGITS}g}")
    path.write_text("{ not json")  # unreadable: rewritten
    assert write_json(path, stored, repeats=stored_repeats) and read_json(path) == rounded(stored)
    assert write_json(path, stored)  # without repeats: always written


def test_the_chaotic_sweep_numbers_repeat_at_their_measured_spread():
    """Only the short-look-ahead and the long-horizon sweep policies' numbers (and what is fitted to them or
    derived from them) get the loose tolerance."""
    from tdcr_lite.paper.sweeps import CHAOTIC_RELATIVE, chaotic, stored_repeats

    assert chaotic(("evaluated", "nr1", "robot_mm", 1)) and chaotic(("fig4_n_r_mm", "10")) and chaotic(("fig3", "slope"))
    assert not chaotic(("evaluated", "nr50", "robot_mean_mm")) and not chaotic(("n_r_curve_mm", "50"))
    assert not chaotic(("n_p_curve_mm", "100")) and not chaotic(("table1", "rows"))
    assert chaotic(("evaluated", "np250", "robot_mm", 4)) and chaotic(("fig5_n_p_mm", "200"))
    assert chaotic(("np50_over_worst_np_ge150",)) and not chaotic(("evaluated", "np150", "robot_mean_mm"))
    assert stored_repeats(("evaluated", "nr1", "robot_mean_mm"), 10.0, 10.0 * (1 + 0.9 * CHAOTIC_RELATIVE))
    assert not stored_repeats(("evaluated", "nr1", "robot_mean_mm"), 10.0, 10.0 * (1 + 1.1 * CHAOTIC_RELATIVE))
    assert not stored_repeats(("evaluated", "np100", "robot_mean_mm"), 10.0, 10.001)
