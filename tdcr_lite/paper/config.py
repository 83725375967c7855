"""The shipped configuration, written out: what every shipped model is trained with, and where every artefact lives.

Every value is literal. Where a value is not the paper's (or the dataclass default, which is the paper's where the
paper gives one), the comment names the tuning record it was chosen by: `figures/<name>_tuning.json`, written by
`tdcr-lite tune-policy`, with every candidate in docs/tuning.md. Paths are relative to the repository and resolved
by `path` against it, so the commands work from any folder of a checkout.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..augmentation import AugmentationConfig
from ..collect import CollectionConfig
from ..policy import PolicyConfig
from ..surrogate import SurrogateConfig
from ..train_policy import PolicyTrainConfig
from ..train_surrogate import SurrogateTrainConfig

REPO = Path(__file__).resolve().parents[2]  # the checkout this package lives in


def path(relative) -> Path:
    """An artefact path of the repository, absolute. Refuses, with a clear message, when the package does not sit in
    a checkout (the shipped data and checkpoints are not part of an installed wheel). An absolute path is
    returned as it is."""
    if Path(relative).is_absolute():
        return Path(relative)
    if not (REPO / "data_sample").is_dir():
        raise FileNotFoundError(f"{REPO / 'data_sample'}: the shipped data are not next to the package; install "
                                "tdcr_lite from a clone of the repository (pip install -e .)")
    return REPO / relative


# ------------------------------------------------------------------ artefacts (relative to the repository)
DATASET = "data_sample/tdcr_sample.npz"  # the tiny dataset (`tdcr-lite make-data`)
SURROGATE = "data_sample/surrogate_tiny.pt"  # the GRU surrogate of eq. (1) every policy trains through
MLP = "data_sample/mlp_tiny.pt"  # the memoryless baseline surrogate
FIGURES = "figures"  # reproduced figures and the numbers behind them
POLICY_DIR = "data_sample/policies"  # the sweep policies of Fig. 4 and 5, named by content: `registry.checkpoint`
TUNING_DIR = "data_sample/tuning"  # the tuning candidates' checkpoints (not shipped; `tdcr-lite tune-policy`)
JACOBIAN_SWEEP = "figures/jacobian_sweep.json"  # the Jacobian baseline's swept gain and damping
SHIPPED_DATA_LIMIT_MB = 15.0  # data_sample/'s tracked files at most, MB (10^6 bytes): what the course and the main
#   job load
RUN_RECORD = "build/run_record.json"  # the main job's timings and code version (untracked: figures/ stays clean)

# ------------------------------------------------------------------ the dataset
COLLECTION = CollectionConfig(
    n_sessions=40, duration_s=30.0, seed=0,
    path_types=("circle", "square", "triangle", "segment", "arc", "stroke", "hold"),
    speed_mm_s=(12.0, 90.0), size_mm=(30.0, 120.0), offset_mm=(50.0, 50.0, 25.0), tilt_rad=0.3, hold_s=(0.5, 2.0),
    mode_probability=(0.2, 0.3, 0.5), gain_per_s=(1.0, 6.0), damping=(0.1, 0.5), rotation_weight_mm_per_rad=100.0,
    bias_std_mm_s=0.5, sine_amplitude_mm_s=1.0, sine_hz=(0.1, 3.0), walk_std_mm_s=0.05, walk_decay=0.995,
    exclusion_mm=5.0, exclusion_run_mm=30.0, reach_tolerance_mm=2.0, theta_limit_rad=1.0)

# ------------------------------------------------------------------ the surrogates (eq. 1)
GRU = SurrogateConfig(kind="gru", hidden=128, layers=2, head_hidden=128, dropout=0.3)
MLP_BASELINE = SurrogateConfig(kind="mlp", hidden=128, layers=2, head_hidden=128, dropout=0.3)
SURROGATE_TRAIN = SurrogateTrainConfig(
    iterations=2500, batch_size=64, warmup_steps=50, rollout_steps=50, lr=2e-3, lr_final=1e-4, weight_decay=3e-4,
    grad_clip=2.0, val_every=250, val_windows=192, checkpoint_every=250, seed=0, split_seed=0, weight_motor=0.5,
    weight_velocity=0.01, weight_position=0.05, weight_rotation=160.0)

# ------------------------------------------------------------------ the policies (eq. 5-10, section III)
POLICY = PolicyConfig(hidden=128, layers=2, dropout=0.0, lookahead=50, use_state=True, position_only=False,
                      state_dim=128,  # state_dim: the surrogate's hidden width
                      reference_encoding="absolute")  # the paper's standardised inputs
RELATIVE_POLICY = replace(POLICY, reference_encoding="relative")  # references seen from the pose
POSITION_ONLY_POLICY = replace(RELATIVE_POLICY, position_only=True)  # the position-only row: 3 of the 6 pose numbers
NO_STATE_POLICY = replace(POLICY, use_state=False)  # the ablation without the surrogate state h_t as input
AUGMENTATION = AugmentationConfig(  # section III, every value the paper's (= AugmentationConfig(), tested)
    bias_mm=20.0, bias_rad=0.1,  # orientation amplitudes 0.1 rad, the paper's: orientation_amplitude_tuning.json
    sine_amplitude_mm=25.0, sine_amplitude_rad=0.1, sine_max_hz=0.25, rate_hz=50.0,
    step_probability=0.001, step_mm=20.0, step_rad=0.1,  # position amplitudes x 1: position_scale_tuning.json
    mask_probability=0.5,  # P(M_d = 1), the paper's: mask_probability_tuning.json
    use_bias=True, use_sine=True, use_walk=True, use_mask=True, shared_mask=False)


AUGMENTED_ACTION_WEIGHT = 0.001111  # alpha of the augmented policies (10/9 / 1000): seed tuning's choice at N_p = 100
DATASET_REF_ACTION_WEIGHT = 0.0003704  # alpha of the unperturbed ones: the same (figures/seed_tuning.json)


# The N_p = 100 configuration: N_p from one-seed tuning on the figure eight (figures/horizon_tuning.json), each
# alpha chosen over training seeds 0-2 on the tuning set (figures/seed_tuning.json's "shipped_choice", `tdcr-lite
# seed-tuning`) around one-seed tuning's screen of the whole grid (action_weight_tuning.json,
# dataset_ref_action_weight_tuning.json): the shipped one, and seed tuning's reference.
SHORT_HORIZON_STEPS = 100
SHORT_AUGMENTED_ACTION_WEIGHT = AUGMENTED_ACTION_WEIGHT
SHORT_DATASET_REF_ACTION_WEIGHT = DATASET_REF_ACTION_WEIGHT


def short_horizon(tcfg: PolicyTrainConfig) -> PolicyTrainConfig:
    """tcfg at N_p = 100 with the alpha seed tuning chose there for its reference base (perturbed or not)."""
    alpha = SHORT_AUGMENTED_ACTION_WEIGHT if tcfg.augment else SHORT_DATASET_REF_ACTION_WEIGHT
    return replace(tcfg, horizon_steps=SHORT_HORIZON_STEPS, action_weight=alpha)


# The paper's N_p = 250 with the alpha seed tuning chose there for each reference base, as the mean over training
# seeds 0-2 on the tuning set (figures/seed_tuning.json, `tdcr-lite seed-tuning`): the seed study's N_p = 250 arms.
PAPER_HORIZON_STEPS = 250
PAPER_AUGMENTED_ACTION_WEIGHT = 0.0003704  # 1/3 of the N_p = 100 choice (one grid step of x 3)
PAPER_DATASET_REF_ACTION_WEIGHT = 0.0001235  # 1/3 of the N_p = 100 choice


def paper_horizon(tcfg: PolicyTrainConfig) -> PolicyTrainConfig:
    """tcfg at the paper's N_p = 250 with the alpha seed tuning chose there for its reference base."""
    alpha = PAPER_AUGMENTED_ACTION_WEIGHT if tcfg.augment else PAPER_DATASET_REF_ACTION_WEIGHT
    return replace(tcfg, horizon_steps=PAPER_HORIZON_STEPS, action_weight=alpha)


def _train(augment: bool, augmentation: AugmentationConfig, motion_weight: float, reference: str = "measured",
           seed: int = 0, action_weight: float = AUGMENTED_ACTION_WEIGHT) -> PolicyTrainConfig:
    """The training configuration every shipped policy shares, literal, with what sets them apart."""
    return PolicyTrainConfig(
        iterations=600, batch_size=32, warmup_steps=50,
        horizon_steps=100,  # N_p: horizon_tuning.json (the paper's 250). Over ten seeds N_p = 250 tracks better
        #   (figures/seeds.md), but on this robot its closed loops are chaotic (the encoders' quantisation): a run
        #   moves by up to 6 % on another CPU's kernels (figures/seed_kernel_spread.json). Table I, the figures and
        #   the course ship N_p = 100, whose runs repeat; N_p = 250 is `paper_horizon`, measured over seeds.
        augment=augment, reference=reference, augmentation=augmentation, lr=1e-3, lr_final=1e-4, weight_decay=0.0,
        grad_clip=1.0, val_every=100, val_windows=64, checkpoint_every=100, seed=seed, split_seed=0,
        position_weight=0.001 / 3, rotation_weight=40.0 / 3,  # eq. (9): the authors' pose weights
        action_weight=action_weight,  # alpha of eq. (9), tuned for each reference base (above)
        discount=1.0,  # lambda of eq. (7)
        motion_weight=motion_weight)  # beta |a|^2, not in the paper


SHIPPED = {  # name -> (checkpoint, policy config, training config): the rows of Table I
    # the paper's method: the measured future poses, augmented (section III), the paper's inputs
    "augmented": ("data_sample/policy_augmented.pt", POLICY, _train(True, AUGMENTATION, 0.0)),
    # the paper's "Dataset Ref (w/o aug.)": the commanded references of the data, unshifted, the paper's inputs
    "non_augmented": ("data_sample/policy_non_augmented.pt", POLICY, _train(False, AUGMENTATION, 0.0,
                                                                            reference="commanded",
                                                                            action_weight=DATASET_REF_ACTION_WEIGHT)),
    # the measured future poses without augmentation (they always agree with the state): a stronger ablation
    "measured_ref": ("data_sample/policy_measured_ref.pt", POLICY,
                     _train(False, AUGMENTATION, 0.0, action_weight=DATASET_REF_ACTION_WEIGHT)),
    # beyond the paper: the augmented policy with references relative to the current pose
    "augmented_relative": ("data_sample/policy_augmented_relative.pt", RELATIVE_POLICY,
                           _train(True, AUGMENTATION, 0.0)),
    # the paper's augmentation, with which its beta (1e-4) was chosen over seeds at N_p = 100 (figures/seed_tuning.json;
    #   the one-seed screen motion_weight_tuning.json), where seed tuning measured it better than at N_p = 250
    "position_only": ("data_sample/policy_position_only.pt", POSITION_ONLY_POLICY,
                      short_horizon(_train(True, AUGMENTATION, 1e-4))),
}

# ------------------------------------------------------------------ the ablation (beyond the paper)
ABLATION_DIR = "data_sample/ablation"
ABLATION = {  # name -> (checkpoint, policy config, training config, surrogate it trains through, what it removes)
    "commanded_augmented": (f"{ABLATION_DIR}/commanded_augmented.pt", POLICY,
                            _train(True, AUGMENTATION, 0.0, reference="commanded"), "gru",
                            "perturbations on the commanded references instead of the measured poses"),
    "non_augmented_relative": (f"{ABLATION_DIR}/non_augmented_relative.pt", RELATIVE_POLICY,
                               _train(False, AUGMENTATION, 0.0, reference="commanded",
                                      action_weight=DATASET_REF_ACTION_WEIGHT), "gru",
                               "Dataset Ref with references relative to the pose"),
    "augmented_no_state": (f"{ABLATION_DIR}/augmented_no_state.pt", NO_STATE_POLICY, _train(True, AUGMENTATION, 0.0),
                           "gru", "the surrogate state h_t as policy input"),
    "augmented_memoryless": (f"{ABLATION_DIR}/augmented_memoryless.pt", POLICY, _train(True, AUGMENTATION, 0.0),
                             "mlp", "the recurrent surrogate (trained through the memoryless MLP)"),
    "augmented_seed1": (f"{ABLATION_DIR}/augmented_seed1.pt", POLICY, _train(True, AUGMENTATION, 0.0, seed=1),
                        "gru", "nothing: the augmented policy's second training seed"),
    "non_augmented_seed1": (f"{ABLATION_DIR}/non_augmented_seed1.pt", POLICY,
                            _train(False, AUGMENTATION, 0.0, reference="commanded", seed=1,
                                   action_weight=DATASET_REF_ACTION_WEIGHT), "gru",
                            "nothing: Dataset Ref's second training seed"),
}

# ------------------------------------------------------------------ Fig. 4 and 5: the sweep policies
SWEEP_ITERATIONS = SHIPPED["augmented"][2].iterations  # per sweep policy: the shipped policies' budget
N_P_VALUES = (50, 100, 150, 200, 250)  # Fig. 5
N_R_VALUES = (1, 10, 25, 50, 75)  # Fig. 4
