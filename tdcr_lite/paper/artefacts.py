"""Where every shipped artefact lives, relative to the repository; `path` makes one absolute.

Paths are resolved against the checkout this package sits in, so the commands work from any folder of it.
What each model is trained with is `config`.
"""
from __future__ import annotations

from pathlib import Path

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


DATASET = "data_sample/tdcr_sample.npz"  # the tiny dataset (`tdcr-lite make-data`)
SURROGATE = "data_sample/surrogate_tiny.pt"  # the GRU surrogate of eq. (1) every policy trains through
MLP = "data_sample/mlp_tiny.pt"  # the memoryless baseline surrogate
FIGURES = "figures"  # reproduced figures and the numbers behind them
POLICY_DIR = "data_sample/policies"  # the sweep policies of Fig. 4 and 5, named by content: `registry.checkpoint`
TUNING_DIR = "data_sample/tuning"  # the tuning candidates' checkpoints (not shipped; `tdcr-lite tune-policy`)
ABLATION_DIR = "data_sample/ablation"  # the ablation policies
JACOBIAN_SWEEP = "figures/jacobian_sweep.json"  # the Jacobian baseline's swept gain and damping
RUN_RECORD = "build/run_record.json"  # the main job's timings and code version (untracked: figures/ stays clean)
SHIPPED_DATA_LIMIT_MB = 15.0  # data_sample/'s tracked files at most, MB (10^6 bytes): what the course and the main
#   job load

CHECKPOINTS = {  # a `config.SHIPPED` or `config.ABLATION` name -> its checkpoint
    "augmented": "data_sample/policy_augmented.pt",
    "non_augmented": "data_sample/policy_non_augmented.pt",
    "measured_ref": "data_sample/policy_measured_ref.pt",
    "augmented_relative": "data_sample/policy_augmented_relative.pt",
    "position_only": "data_sample/policy_position_only.pt",
    **{name: f"{ABLATION_DIR}/{name}.pt" for name in (
        "commanded_augmented", "non_augmented_relative", "augmented_no_state", "augmented_memoryless",
        "augmented_seed1", "non_augmented_seed1")},
}
