import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from tdcr_lite import data  # noqa: E402
from tdcr_lite.collect import CollectionConfig, collect  # noqa: E402
from tdcr_lite.course.widgets import AugmentationExplorer, augmentation_distribution, augmentation_view, segment  # noqa: E402


@pytest.fixture(scope="module")
def tiny():
    return data.from_collection(collect(CollectionConfig(n_sessions=3, duration_s=8.0, seed=4)))


def test_view_draws_the_path_each_component_and_the_reference(tiny):
    out = augmentation_view(tiny, session=1, start_step=20, horizon=100, seed=2)
    assert out["reference"].shape == (1, 100, 6)
    assert len(out["figure"].axes) == 7  # the xy plane and six axes over time
    base = segment(tiny, 1, 20, 100)
    np.testing.assert_array_equal(out["figure"].axes[0].lines[0].get_xydata(), base[0, 1:, :2].numpy())
    lines = {line.get_label(): line for line in out["figure"].axes[0].lines}
    np.testing.assert_allclose(lines["augmented reference"].get_xydata(), out["reference"][0, :, :2].numpy())
    assert lines["masked base"].get_zorder() > lines["augmented reference"].get_zorder()  # drawn on top, visible


def test_segment_rejects_a_window_that_does_not_fit(tiny):
    with pytest.raises(ValueError, match="does not fit"):
        segment(tiny, 1, 350, 100)


def test_setting_widget_values_reruns_the_callback(tiny):
    explorer = AugmentationExplorer(tiny, horizon=100)
    explorer.controls["seed"].value = 5
    first = explorer.last
    assert first is not None and first["config"].use_sine
    explorer.controls["use_sine"].value = False
    assert torch.count_nonzero(explorer.last["parts"]["sine"]) == 0
    explorer.controls["bias_mm"].value = 0.0
    assert torch.count_nonzero(explorer.last["parts"]["bias"][..., :3]) == 0
    assert torch.count_nonzero(explorer.last["parts"]["bias"][..., 3:]) > 0  # orientation bias untouched
    explorer.controls["use_mask"].value = False
    assert explorer.last["config"].use_mask is False
    # The widget result is exactly the plain function's result for the same values.
    direct = augmentation_view(tiny, horizon=100, **explorer.values())
    assert torch.equal(direct["reference"], explorer.last["reference"])


def test_distribution_stays_within_the_bounds_of_its_components(tiny):
    out = augmentation_distribution(tiny, n_samples=64, session=0, horizon=100, seed=1)
    dev = out["perturbation"]
    assert dev.shape == out["deviation"].shape == (64, 100, 6)
    # bias + sine bound almost every deviation; a walk step (p = 0.001 per step) adds at most 20 mm more.
    assert np.percentile(np.abs(dev[..., :3]), 99) <= 20 + 25 + 20
    assert np.abs(dev[..., :3]).mean() > 5.0  # it does perturb
    assert abs(dev[..., :3].mean()) < 5.0  # symmetric about the path


def test_the_explorer_leaves_no_figure_open(tiny):
    """An open figure is shown again by the inline backend below the cell and after every callback (a stale copy
    under the widget); the explorer closes each figure once it is in the widget's output."""
    import matplotlib.pyplot as plt

    plt.close("all")
    explorer = AugmentationExplorer(tiny, horizon=100)
    explorer.update()
    explorer.controls["bias_mm"].value = 30.0
    assert plt.get_fignums() == []
    assert len(explorer.last["figure"].axes) == 7  # closed, still a complete figure
