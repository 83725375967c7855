"""Interactive explorer of the reference augmentation (notebook 03).

The logic is in plain functions, `augmentation_view` and `augmentation_distribution`, which take the dataset and
the parameter values and return the figure and the numbers behind it; the widget only collects values and calls
them. Tests and notebooks call the functions directly, or set a control's `.value` and read `explorer.last`.
"""
from __future__ import annotations

import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import torch

from ..augmentation import AugmentationConfig, augment
from ..data import Dataset

POSE_LABELS = ("x (mm)", "y (mm)", "z (mm)", "rx (rad)", "ry (rad)", "rz (rad)")
COMPONENTS = ("bias", "sine", "walk")
# Slider ranges for the numeric parameters: (min, max, step).
RANGES = {
    "bias_mm": (0.0, 60.0, 1.0), "bias_rad": (0.0, 0.4, 0.01),
    "sine_amplitude_mm": (0.0, 60.0, 1.0), "sine_amplitude_rad": (0.0, 0.4, 0.01),
    "sine_max_hz": (0.0, 2.0, 0.05), "step_probability": (0.0, 0.05, 0.001),
    "step_mm": (0.0, 60.0, 1.0), "step_rad": (0.0, 0.4, 0.01), "mask_probability": (0.0, 1.0, 0.05),
}


def segment(dataset: Dataset, session: int, start_step: int, horizon: int) -> torch.Tensor:
    """Measured poses of one session from start_step: the first pose and the next `horizon`, (1, 1 + horizon, 6)."""
    rows = dataset.rows(session)
    first = rows.start + start_step
    if start_step < 0 or first + horizon >= rows.stop:
        raise ValueError(f"segment: session {session} has {rows.stop - rows.start} steps; "
                         f"start_step {start_step} + horizon {horizon} does not fit")
    return torch.as_tensor(dataset.obs[first:first + horizon + 1, 18:24], dtype=torch.float64)[None]


def augmentation_view(dataset: Dataset, session: int = 1, start_step: int = 0, horizon: int = 250, seed: int = 0,
                      **config_values) -> dict:
    """One augmented reference on a real segment: the xy plane and each axis over time, with each component.

    config_values: any AugmentationConfig fields. Returns {'figure', 'base', 'reference', 'parts', 'config'}.
    """
    cfg = AugmentationConfig(**config_values)
    base = segment(dataset, session, start_step, horizon)
    frames, parts = augment(base, cfg, seed=seed)
    t = np.arange(1, horizon + 1) * dataset.dt_s
    path, masked, ref = base[0, 1:].numpy(), parts["base"][0].numpy(), frames[0].numpy()
    fig = plt.figure(figsize=(11, 6))
    grid = fig.add_gridspec(3, 3)
    ax = fig.add_subplot(grid[:, 0])
    ax.plot(path[:, 0], path[:, 1], "k", lw=2, label="measured path")
    ax.plot(ref[:, 0], ref[:, 1], color="tab:red", label="augmented reference")
    ax.plot(masked[:, 0], masked[:, 1], "--", color="tab:grey", lw=2.5, zorder=4, label="masked base")  # on top
    ax.scatter(*base[0, 0, :2].numpy(), color="k", zorder=3, label="first pose")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    for d in range(6):
        a = fig.add_subplot(grid[d % 3, 1 + d // 3])
        a.plot(t, path[:, d], "k", lw=1.5)
        a.plot(t, ref[:, d], color="tab:red")
        if d < 5:
            for name, colour in zip(COMPONENTS, ("tab:blue", "tab:orange", "tab:green")):
                a.plot(t, masked[:, d] + parts[name][0, :, d].numpy(), color=colour, lw=0.8, alpha=0.8,
                       label=f"base + {name}" if d == 0 else None)
        a.set_ylabel(POSE_LABELS[d])
        if d % 3 == 2:
            a.set_xlabel("time (s)")
    fig.axes[1].legend(fontsize=9)
    fig.suptitle(f"session {session}, from step {start_step}, seed {seed}; bias +-{cfg.bias_mm:g} mm, "
                 f"+-{cfg.bias_rad:g} rad; sine <= {cfg.sine_amplitude_mm:g} mm; P(follow the path) "
                 f"{cfg.mask_probability:g}")
    fig.tight_layout()
    return {"figure": fig, "base": base, "reference": frames, "parts": parts, "config": cfg}


def augmentation_distribution(dataset: Dataset, n_samples: int = 256, session: int = 1, horizon: int = 250,
                              seed: int = 0, **config_values) -> dict:
    """Many augmented references of one session: the perturbation delta = reference - masked base over time
    (median and 5-95 % band) and its histogram at the last step, per perturbed dimension.

    Returns {'figure', 'perturbation' (n, T, 6), 'deviation' (n, T, 6) = reference - measured path, which also
    holds the mask's static setpoints}."""
    cfg = AugmentationConfig(**config_values)
    rows = dataset.rows(session)
    n_steps = rows.stop - rows.start
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, n_steps - horizon - 1, n_samples)
    base = torch.cat([segment(dataset, session, int(s), horizon) for s in starts])
    frames, parts = augment(base, cfg, seed=seed)
    deviation = (frames - base[:, 1:]).numpy()  # (n, T, 6)
    perturbation = (frames - parts["base"]).numpy()
    t = np.arange(1, horizon + 1) * dataset.dt_s
    fig, axes = plt.subplots(2, 5, figsize=(13, 4.5))
    for d in range(5):
        lo, mid, hi = np.percentile(perturbation[:, :, d], [5, 50, 95], axis=0)
        axes[0, d].fill_between(t, lo, hi, alpha=0.3)
        axes[0, d].plot(t, mid)
        axes[0, d].set_title(f"reference - masked base, {POSE_LABELS[d]}", fontsize=9)
        axes[0, d].set_xlabel("time (s)")
        axes[1, d].hist(perturbation[:, -1, d], bins=30)
        axes[1, d].set_xlabel(f"at {t[-1]:.0f} s, {POSE_LABELS[d]}")
    fig.tight_layout()
    return {"figure": fig, "perturbation": perturbation, "deviation": deviation}


class AugmentationExplorer:
    """ipywidgets controls for every AugmentationConfig parameter, each component on or off, the segment and
    the seed. Changing any control redraws `augmentation_view` into `output`; the latest result is `last`."""

    def __init__(self, dataset: Dataset, horizon: int = 250, config: AugmentationConfig = AugmentationConfig()):
        import ipywidgets as w

        self.dataset, self.horizon = dataset, horizon
        defaults = dataclasses.asdict(config)
        self.controls = {}
        for name, (lo, hi, step) in RANGES.items():
            self.controls[name] = w.FloatSlider(value=defaults[name], min=lo, max=hi, step=step, description=name,
                                                readout_format=".3f", continuous_update=False,
                                                style={"description_width": "150px"}, layout=w.Layout(width="420px"))
        for name in ("use_bias", "use_sine", "use_walk", "use_mask", "shared_mask"):
            self.controls[name] = w.Checkbox(value=defaults[name], description=name)
        n_steps = {s: dataset.rows(s).stop - dataset.rows(s).start for s in dataset.session_ids}
        self.controls["session"] = w.Dropdown(options=dataset.session_ids, value=dataset.session_ids[1 % len(n_steps)],
                                              description="session")
        self.controls["start_step"] = w.IntSlider(value=0, min=0, max=min(n_steps.values()) - horizon - 1, step=10,
                                                  description="start step", continuous_update=False)
        self.controls["seed"] = w.IntText(value=0, description="seed")
        self.output = w.Output()
        self.last = None
        for control in self.controls.values():
            control.observe(self._changed, names="value")
        sliders = [self.controls[n] for n in RANGES]
        boxes = [self.controls[n] for n in ("use_bias", "use_sine", "use_walk", "use_mask", "shared_mask")]
        picks = [self.controls[n] for n in ("session", "start_step", "seed")]
        self.widget = w.VBox([w.HBox([w.VBox(sliders), w.VBox(boxes + picks)]), self.output])

    def values(self) -> dict:
        """Current control values as keyword arguments of `augmentation_view`."""
        return {name: control.value for name, control in self.controls.items()}

    def update(self) -> dict:
        """Recompute the view from the controls (what a change of any control does)."""
        from IPython.display import display

        self.last = augmentation_view(self.dataset, horizon=self.horizon, **self.values())
        with self.output:
            self.output.clear_output(wait=True)
            display(self.last["figure"])
        # closed once shown: an open figure is shown again by the inline backend below the cell and after every
        # callback (a stale copy under the widget, stray images in the log); the object itself stays usable
        plt.close(self.last["figure"])
        return self.last

    def _changed(self, change) -> None:
        self.update()
