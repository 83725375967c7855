"""Fig. 3-5 helpers on hand-made numbers (headless)."""
import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

from tdcr_lite.paper import artefacts, sweeps
from tdcr_lite.paper.training import entry


def _ev(pairs):
    return {name: {"surrogate_mean_mm": s, "robot_mean_mm": r} for name, (s, r) in pairs.items()}


def test_correlation_recovers_a_known_line():
    ev = _ev({f"p{k}": (s, 0.45 * s + 3.0) for k, s in enumerate([5.0, 10.0, 20.0, 40.0])})
    fit = sweeps.correlation(ev)
    assert fit["slope"] == pytest.approx(0.45) and fit["intercept_mm"] == pytest.approx(3.0)
    assert fit["pearson_r"] == pytest.approx(1.0) and fit["n_policies"] == 4
    noisy = _ev({"a": (1.0, 5.0), "b": (2.0, 1.0), "c": (3.0, 4.0), "d": (4.0, 2.0)})
    assert abs(sweeps.correlation(noisy)["pearson_r"]) < 0.5
    with pytest.raises(ValueError, match="at least 3"):
        sweeps.correlation(_ev({"a": (1.0, 1.0), "b": (2.0, 2.0)}))


def test_one_diverging_policy_alone_makes_r_large_and_the_fit_says_so():
    # surrogate and robot errors unrelated among the policies that track, one policy far off on both
    ev = _ev({"a": (10.0, 14.0), "b": (12.0, 11.0), "c": (9.0, 13.0), "d": (11.0, 10.0), "far": (150.0, 220.0)})
    fit = sweeps.correlation(ev)
    assert fit["pearson_r"] > 0.99 and fit["n_diverged"] == 1
    assert fit["pearson_r_tracking"] < 0 and fit["spearman_r_tracking"] < 0
    x = np.array([10.0, 12.0, 9.0, 11.0, 150.0])
    y = np.array([14.0, 11.0, 13.0, 10.0, 220.0])
    assert fit["surrogate_slope"] == pytest.approx(np.polyfit(y, x, 1)[0])  # the paper's orientation


def test_sweep_configs_share_the_base_point_and_vary_one_thing():
    cfgs = sweeps.sweep_configs()
    assert {f"np{v}" for v in sweeps.N_P_VALUES} <= set(cfgs)
    assert f"nr{sweeps.BASE_N_R}" not in cfgs  # the N_p sweep's base point serves both figures
    for v in sweeps.N_P_VALUES:
        _, p, t = cfgs[f"np{v}"]
        assert t.horizon_steps == v and p.lookahead == sweeps.BASE_N_R and t.augment
    for v in sweeps.N_R_VALUES:
        name = sweeps.point_name("nr", v)
        path, p, t = cfgs[name] if name in cfgs else entry(name)[:3]
        assert p.lookahead == v and t.horizon_steps == sweeps.BASE_N_P
    base = sweeps.point_name("np", sweeps.BASE_N_P)
    # the base point is the shipped augmented policy: the sweeps' budget and N_p are the shipped ones
    assert base == "augmented" and cfgs[f"np{sweeps.BASE_N_P}"][0] == artefacts.CHECKPOINTS["augmented"]
    ev = {name: {"robot_mean_mm": float(k)} for k, name in enumerate([*cfgs, "augmented"])}
    nr = sweeps.curve(ev, "nr", sweeps.N_R_VALUES)
    assert sorted(nr) == sorted(sweeps.N_R_VALUES) and nr[sweeps.BASE_N_R] == ev[base]["robot_mean_mm"]


def test_figures_draw_headless():
    ev = _ev({"a": (5.0, 4.0), "b": (10.0, 8.0), "c": (20.0, 11.0)})
    fig = sweeps.fig3(ev, sweeps.correlation(ev))
    points = fig.axes[0].collections  # the sweep policies and the others (here all three: no sweep names)
    assert sum(len(c.get_offsets()) for c in points) == 3
    assert any("x surrogate" in t.get_text() and "r = " in t.get_text() for t in fig.axes[0].get_legend().get_texts())
    labels = sorted(t.get_text() for t in fig.axes[0].texts)
    assert labels == ["a", "b", "c"]
    fig = sweeps.fig_curve({50: 30.0, 100: 12.0, 250: 10.0}, "N_p", "t", {50: 20.0, 100: 8.0, 250: 7.0}, {50: 124.94})
    lines = fig.axes[0].lines
    assert np.allclose(lines[0].get_ydata(), [30.0, 12.0, 10.0]) and np.allclose(lines[1].get_ydata(), [20.0, 8.0, 7.0])
    assert lines[2].get_ydata()[0] == 124.94 and "the paper" in fig.axes[0].get_legend().get_texts()[2].get_text()
