"""How the shipped choices of the policies were made: the tuning steps (the Jacobian's sweep is `jacobian_sweep`).

Everything is tuned on the robot, never on a test path. On the tuning figure eight (`TUNING`), six
choices of the shipped training configuration, one after the other (`TUNINGS`, `tdcr-lite tune-policy`): alpha
(for the augmented policy and, again, for Dataset Ref), N_p, the position-only policy's motion weight beta (not in the paper), then the augmentation's orientation
amplitude, the scale of its position amplitudes, and its mixing mask. Each step varies one field of a shipped
configuration at N_p = 100 (`TUNED`, `config.SHIPPED_HORIZON`), every other field at its value there, and writes
figures/<choice>_tuning.json with its candidates and the one it chose; `config` keeps the chosen values
(`shipped_choices`, tested against the records). One seed per candidate is one draw: `seed_tuning` chooses alpha
and beta again over training seeds 0-2 at the shipped N_p = 100, in the grid around this screen's choice, and that
choice is what `config` ships (SEED_TUNED); it does the same at the paper's N_p = 250 (`config.PAPER_HORIZON`). Candidates are named by `registry.checkpoint`, so one that is the shipped policy, a sweep policy or
another step's candidate is that checkpoint, trained once.
"""
from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

from tdcr_lite import trajectories
from tdcr_lite.atomic import read_json, write_json
from tdcr_lite.evaluation import summarise, track_many
from tdcr_lite.robot import RobotParams
from tdcr_lite.deployment import load_controller
from tdcr_lite.augmentation import AugmentationConfig
from tdcr_lite.train_policy import PolicyTrainConfig
from tdcr_lite.paper import artefacts, config
from tdcr_lite.paper.training import shipped_surrogate, train_configs, trained

from . import resumable
from .checkpoints import entry as study_entry

logger = logging.getLogger(__name__)

TUNING = ("figure8", 38.0)  # the tuning trajectory (name, speed mm/s): not one of the test letters

# ------------------------------------------------------------------ the policy tuning steps, in order
ACTION_WEIGHTS = (10.0 / 9, 0.4, 0.1111, 0.04, 0.01111, 0.003704, 0.001111, 0.0003704, 0.0)  # candidates for alpha,
#   1/(mm/s)^2; the first is the authors'; 0 is measured to show what the smoothing term does, never chosen
HORIZONS = (100, 250)  # candidates for N_p, steps; 250 is the paper's
MOTION_WEIGHTS = (0.0, 1e-5, 1e-4, 1e-3, 1e-2)  # candidates for beta of the position-only policy, 1/(mm/s)^2; 0 is eq. (9)
ORIENTATION_AMPLITUDES_RAD = (0.1, 0.05, 0.0)  # candidates for the orientation amplitudes, rad; 0.1 is the paper's
POSITION_SCALES = (1.0, 0.5, 0.25)  # candidates for the scale of the position amplitudes; 1 is the paper's
MASK_PROBABILITIES = (0.5, 0.75, 1.0)  # candidates for P(M_d = 1); 0.5 is the paper's, 1 always follows the path


def alpha_is_positive(alpha: float) -> bool:
    """alpha > 0: eq. (9)'s penalty on aggressive control effort is part of the method."""
    return alpha > 0


TUNED = {name: spec.train for name, spec in config.SHIPPED.items()}  # each shipped policy's
#   training configuration at N_p = 100, where this one-seed tuning ran: every candidate varies it
PAPER = AugmentationConfig()  # section III's values, the scale of the amplitude candidates


def with_amplitudes(cfg: PolicyTrainConfig, orientation_rad: float | None = None,
                    position_scale: float | None = None) -> PolicyTrainConfig:
    """cfg with section III's three orientation amplitudes (bias, sine, step) set to orientation_rad (rad) and/or
    its three position amplitudes set to the paper's times position_scale."""
    aug = cfg.augmentation
    if orientation_rad is not None:
        aug = replace(aug, bias_rad=orientation_rad, sine_amplitude_rad=orientation_rad, step_rad=orientation_rad)
    if position_scale is not None:
        aug = replace(aug, bias_mm=PAPER.bias_mm * position_scale, step_mm=PAPER.step_mm * position_scale,
                      sine_amplitude_mm=PAPER.sine_amplitude_mm * position_scale)
    return replace(cfg, augmentation=aug)


def with_mask_probability(cfg: PolicyTrainConfig, p: float) -> PolicyTrainConfig:
    """cfg with section III's mixing-mask probability P(M_d = 1) set to p."""
    return replace(cfg, augmentation=replace(cfg.augmentation, mask_probability=p))


def tuning_error(path, model=None, params: RobotParams = RobotParams()) -> dict:
    """One policy checkpoint on the tuning figure eight at the three speeds, on the robot: summarise(...)."""
    ctrl = load_controller(artefacts.path(path), model or shipped_surrogate())
    refs = [trajectories.letter(TUNING[0], v, params) for v in trajectories.SPEEDS_MM_S]
    return summarise(track_many(ctrl, refs, params))


def _tune(field: str, candidates: dict, report_name: str, data_path, out_dir, progress, eligible=None) -> dict:
    """Train (or resume) {value: (checkpoint, PolicyConfig, PolicyTrainConfig)}, measure each with
    `tuning_error`, keep the lowest step-weighted position error among the eligible values (eligible: a rule
    (value -> bool, its docstring the reason) for a value measured but not a choice of the method; default all);
    write figures/<report_name>. Each row records its checkpoint's weight digest ("sha256"); a row of the report
    already there whose value and digest are unchanged is kept, not measured again."""
    todo = {v: spec for v, spec in candidates.items() if not trained(spec[0], spec[2], spec[1])}
    if todo:  # a finished checkpoint is never trained again: a shipped one has no resumable state beside it
        train_configs(todo, data_path, progress)
    out = Path(out_dir or artefacts.path(artefacts.FIGURES)) / report_name
    before = {(r[field], r.get("sha256")): r for r in (read_json(out)["rows"] if out.exists() else [])}
    model = shipped_surrogate()
    rows = []
    for value, (path, _, _) in candidates.items():
        digest = resumable.digest(artefacts.path(path))
        if (value, digest) in before:
            rows.append(before[value, digest])
        else:
            summary = tuning_error(path, model)
            rows.append({field: value, "checkpoint": str(path), "sha256": digest,
                         **{str(k): v for k, v in summary.items()}})
        logger.info(f"  {field} {value:g}: {rows[-1]['average']['position_mm']:.2f} mm, "
            f"{rows[-1]['average']['orientation_deg']:.2f} deg")
    choosable = [r for r in rows if eligible is None or eligible(r[field])]
    best = min(choosable, key=lambda r: r["average"]["position_mm"])
    report = {"rows": rows, f"best_{field}": best[field], "eligible": [r[field] for r in choosable],
              **({"eligible_rule": eligible.__doc__} if eligible is not None else {}),
              "tuning_trajectory": TUNING[0], "speeds_mm_s": list(trajectories.SPEEDS_MM_S),
              "command": "tdcr-lite tune-policy"}
    write_json(out, report)
    return report


def candidates(base: str, values, vary, tuning_dir=artefacts.TUNING_DIR) -> dict:
    """{value: (checkpoint, PolicyConfig, PolicyTrainConfig)}: the shipped policy `base` (a `config.SHIPPED` name)
    at N_p = 100 (TUNED) with vary(training config, value) applied, each named by `registry.checkpoint` (so a
    candidate that is a shipped, sweep or other step's policy is that checkpoint; the others train into
    tuning_dir)."""
    pcfg, tcfg = config.SHIPPED[base].policy, TUNED[base]
    return {v: study_entry(pcfg, vary(tcfg, v), "gru", tuning_dir)[:3] for v in values}


def tune_action_weight(weights=ACTION_WEIGHTS, data_path=None, out_dir=None, tuning_dir=artefacts.TUNING_DIR,
                       progress: bool = True) -> dict:
    """The documented choice of alpha: one augmented policy per value, each tracking the tuning figure eight at the
    three speeds on the robot; the lowest step-weighted position error among alpha > 0 wins
    (`alpha_is_positive`). Resumable; writes figures/action_weight_tuning.json."""
    configs = candidates("augmented", weights, lambda c, w: replace(c, action_weight=w), tuning_dir)
    return _tune("action_weight", configs, "action_weight_tuning.json", data_path, out_dir, progress,
                 eligible=alpha_is_positive)


def tune_dataset_ref_action_weight(weights=ACTION_WEIGHTS, data_path=None, out_dir=None,
                                   tuning_dir=artefacts.TUNING_DIR, progress: bool = True) -> dict:
    """alpha chosen again for the baseline, "Dataset Ref" (the commanded references, unperturbed), the same way
    (the figure eight, alpha > 0): an alpha that suits the augmented policy must not weaken the policy it is
    compared with. The non-augmented rows train with it. Writes figures/dataset_ref_action_weight_tuning.json."""
    configs = candidates("non_augmented", weights, lambda c, w: replace(c, action_weight=w), tuning_dir)
    return _tune("action_weight", configs, "dataset_ref_action_weight_tuning.json", data_path, out_dir, progress,
                 eligible=alpha_is_positive)


def tune_horizon(horizons=HORIZONS, data_path=None, out_dir=None, tuning_dir=artefacts.TUNING_DIR,
                 progress: bool = True) -> dict:
    """The documented choice of N_p for the shipped policies: the augmented policy, one per horizon, on the tuning
    figure eight. Writes figures/horizon_tuning.json."""
    configs = candidates("augmented", horizons, lambda c, n: replace(c, horizon_steps=n), tuning_dir)
    return _tune("horizon_steps", configs, "horizon_tuning.json", data_path, out_dir, progress)


def tune_motion_weight(weights=MOTION_WEIGHTS, data_path=None, out_dir=None, tuning_dir=artefacts.TUNING_DIR,
                       progress: bool = True) -> dict:
    """The documented choice of beta (bptt.CostWeights.motion) for the position-only policy, on the tuning figure
    eight (position error only counts: the policy is not given an orientation). Writes
    figures/motion_weight_tuning.json."""
    configs = candidates("position_only", weights, lambda c, b: replace(c, motion_weight=b), tuning_dir)
    return _tune("motion_weight", configs, "motion_weight_tuning.json", data_path, out_dir, progress)


def tune_orientation_amplitude(amplitudes=ORIENTATION_AMPLITUDES_RAD, data_path=None, out_dir=None,
                               tuning_dir=artefacts.TUNING_DIR, progress: bool = True) -> dict:
    """The documented choice of the orientation amplitudes of section III (bias, sine and step set alike) for the
    augmented policy, on the tuning figure eight. The paper's +-0.1 rad asks, at a given position, for
    orientations the 6-DOF robot may only reach elsewhere; this measures what that costs here. Writes
    figures/orientation_amplitude_tuning.json."""
    configs = candidates("augmented", amplitudes, lambda c, a: with_amplitudes(c, orientation_rad=a), tuning_dir)
    return _tune("orientation_amplitude_rad", configs, "orientation_amplitude_tuning.json", data_path, out_dir,
                 progress)


def tune_position_scale(scales=POSITION_SCALES, data_path=None, out_dir=None, tuning_dir=artefacts.TUNING_DIR,
                        progress: bool = True) -> dict:
    """The documented choice of the position amplitudes of section III (bias, sine and step, the paper's scaled
    together), on the tuning figure eight. Writes figures/position_scale_tuning.json."""
    configs = candidates("augmented", scales, lambda c, k: with_amplitudes(c, position_scale=k), tuning_dir)
    return _tune("position_scale", configs, "position_scale_tuning.json", data_path, out_dir, progress)


def tune_mask_probability(probabilities=MASK_PROBABILITIES, data_path=None, out_dir=None,
                          tuning_dir=artefacts.TUNING_DIR, progress: bool = True) -> dict:
    """The documented choice of the mixing mask's P(M_d = 1), on the tuning figure eight. With M_d = 0 a
    dimension's reference is the first pose plus the perturbations: a target to converge to rather than a path to
    anticipate. Writes figures/mask_probability_tuning.json."""
    configs = candidates("augmented", probabilities, with_mask_probability, tuning_dir)
    return _tune("mask_probability", configs, "mask_probability_tuning.json", data_path, out_dir, progress)


def shipped_choices() -> dict:
    """{tuning record stem (figures/<stem>_tuning.json): (the field it chose, the value of that field in the shipped
    configuration at N_p = 100, TUNED)}, in the order the choices are made."""
    aug, pos = TUNED["augmented"], TUNED["position_only"]
    return {"action_weight": ("action_weight", aug.action_weight),
            "dataset_ref_action_weight": ("action_weight", TUNED["non_augmented"].action_weight),
            "horizon": ("horizon_steps", aug.horizon_steps), "motion_weight": ("motion_weight", pos.motion_weight),
            "orientation_amplitude": ("orientation_amplitude_rad", aug.augmentation.bias_rad),
            "position_scale": ("position_scale", aug.augmentation.bias_mm / PAPER.bias_mm),
            "mask_probability": ("mask_probability", aug.augmentation.mask_probability)}


TUNINGS = {"alpha": tune_action_weight, "alpha_dataset_ref": tune_dataset_ref_action_weight,
           "horizon": tune_horizon, "motion": tune_motion_weight,
           "orientation": tune_orientation_amplitude, "position": tune_position_scale, "mask": tune_mask_probability}
SEED_TUNED = {"action_weight": "augmented", "dataset_ref_action_weight": "non_augmented",
              "motion_weight": "position_only"}  # record stem -> the arm whose value seed tuning then chose over
#   seeds at N_p = 100 (`seed_tuning.choose_shipped`), in a grid that holds this one-seed screen's choice
RECORDS = {"alpha": "action_weight", "alpha_dataset_ref": "dataset_ref_action_weight", "horizon": "horizon",
           "motion": "motion_weight", "orientation": "orientation_amplitude", "position": "position_scale",
           "mask": "mask_probability"}  # each step of TUNINGS -> the stem of its record (`shipped_choices`)
