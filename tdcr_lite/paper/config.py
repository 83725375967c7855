"""The shipped configuration: what every shipped model is trained with, each setting stated once.

The dataclasses' defaults are the paper's method at a laptop's budget. N_p, the eq. (9) weights and the augmentation
are the paper's (the authors' code's where the paper gives none). The iteration counts and the network sizes are
CPU sizes; `SurrogateConfig.paper()` and `PolicyConfig.paper()` give the paper's. This file states only where a
shipped model departs from the defaults.
Each departure names the tuning record that chose it: `figures/<name>_tuning.json` (`tdcr-lite tune-policy`) or
`figures/seed_tuning.json` (`tdcr-lite seed-tuning`), with every candidate in docs/tuning.md.
Where the artefacts live is `artefacts`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from ..collect import CollectionConfig
from ..policy import PolicyConfig
from ..surrogate import SurrogateConfig
from ..train_policy import PolicyTrainConfig
from ..train_surrogate import SurrogateTrainConfig


@dataclass(frozen=True)
class Horizon:
    """N_p with the alpha of eq. (9) tuned at it for each reference base: perturbed (section III) or the base path
    itself. Alpha in 1/(mm/s)^2."""

    steps: int  # N_p, steps
    augmented_action_weight: float  # alpha of the policies trained on perturbed references
    unperturbed_action_weight: float  # alpha of the policies trained on the base path itself

    def applied(self, tcfg: PolicyTrainConfig) -> PolicyTrainConfig:
        """tcfg at this N_p, with the alpha of its reference base."""
        alpha = self.augmented_action_weight if tcfg.augment else self.unperturbed_action_weight
        return replace(tcfg, horizon_steps=self.steps, action_weight=alpha)

    def training(self, **changes) -> PolicyTrainConfig:
        """The paper's training (the dataclass defaults) with `changes`, at this N_p and its alpha."""
        return self.applied(PolicyTrainConfig(**changes))


# N_p = 100 from one-seed tuning on the figure eight (figures/horizon_tuning.json). Over ten seeds N_p = 250 tracks
# better (figures/seeds.md), but on this robot its closed loops are chaotic (the encoders' quantisation): a run moves
# by up to 6 % on another CPU's kernels (figures/seed_kernel_spread.json). Table I, the figures and the course ship
# N_p = 100, whose runs repeat. Each alpha is the mean's best over training seeds 0-2 on the tuning set
# (figures/seed_tuning.json's "shipped_choice"), around the one-seed screen of the whole grid
# (action_weight_tuning.json, dataset_ref_action_weight_tuning.json).
SHIPPED_HORIZON = Horizon(steps=100, augmented_action_weight=0.001111, unperturbed_action_weight=0.0003704)
# The paper's N_p = 250, each alpha chosen there the same way (figures/seed_tuning.json): the seed study's
# N_p = 250 arms. Both alphas sit one grid step (x 1/3) below their N_p = 100 choice.
PAPER_HORIZON = Horizon(steps=250, augmented_action_weight=0.0003704, unperturbed_action_weight=0.0001235)


@dataclass(frozen=True)
class ShippedPolicy:
    """One shipped or ablation policy: how it is built and trained, and the surrogate it trains through."""

    train: PolicyTrainConfig
    policy: PolicyConfig = PolicyConfig()  # the paper's standardised inputs, absolute references
    surrogate: str = "gru"  # the surrogate it trains through and deploys with: "gru" or the memoryless "mlp"
    removes: str = ""  # an ablation row: what it removes from the augmented policy


# ------------------------------------------------------------------ the dataset and the surrogates (eq. 1)
COLLECTION = CollectionConfig()  # the shipped dataset: 40 sessions of 30 s
GRU = SurrogateConfig()  # the shipped surrogate: a 2 x 128 GRU
MLP_BASELINE = SurrogateConfig(kind="mlp")  # the memoryless baseline of the same width
SURROGATE_TRAIN = SurrogateTrainConfig()  # 2500 iterations

# ------------------------------------------------------------------ the policies of Table I (eq. 5-10, section III)
RELATIVE = PolicyConfig(reference_encoding="relative")  # references seen from the current pose
SHIPPED = {
    # the paper's method: the measured future poses, augmented (section III)
    "augmented": ShippedPolicy(train=SHIPPED_HORIZON.training()),
    # the paper's "Dataset Ref (w/o aug.)": the commanded references of the data, unshifted
    "non_augmented": ShippedPolicy(train=SHIPPED_HORIZON.training(augment=False, reference="commanded")),
    # the measured future poses without augmentation (they always agree with the state): a stronger ablation
    "measured_ref": ShippedPolicy(train=SHIPPED_HORIZON.training(augment=False)),
    # beyond the paper: the augmented policy with references relative to the current pose
    "augmented_relative": ShippedPolicy(train=SHIPPED_HORIZON.training(), policy=RELATIVE),
    # the position-only row: 3 of the 6 pose numbers. Its beta |a|^2 (not in the paper) was chosen over seeds at
    #   N_p = 100 (figures/seed_tuning.json; the one-seed screen motion_weight_tuning.json)
    "position_only": ShippedPolicy(train=SHIPPED_HORIZON.training(motion_weight=1e-4),
                                   policy=replace(RELATIVE, position_only=True)),
}

# ------------------------------------------------------------------ the ablation (beyond the paper)
ABLATION = {
    "commanded_augmented": ShippedPolicy(
        train=SHIPPED_HORIZON.training(reference="commanded"),
        removes="perturbations on the commanded references instead of the measured poses"),
    "non_augmented_relative": ShippedPolicy(
        train=SHIPPED_HORIZON.training(augment=False, reference="commanded"), policy=RELATIVE,
        removes="Dataset Ref with references relative to the pose"),
    "augmented_no_state": ShippedPolicy(
        train=SHIPPED_HORIZON.training(), policy=PolicyConfig(use_state=False),
        removes="the surrogate state h_t as policy input"),
    "augmented_memoryless": ShippedPolicy(
        train=SHIPPED_HORIZON.training(), surrogate="mlp",
        removes="the recurrent surrogate (trained through the memoryless MLP)"),
    "augmented_seed1": ShippedPolicy(
        train=SHIPPED_HORIZON.training(seed=1), removes="nothing: the augmented policy's second training seed"),
    "non_augmented_seed1": ShippedPolicy(
        train=SHIPPED_HORIZON.training(augment=False, reference="commanded", seed=1),
        removes="nothing: Dataset Ref's second training seed"),
}

# ------------------------------------------------------------------ Fig. 4 and 5: the sweep policies
N_P_VALUES = (50, 100, 150, 200, 250)  # Fig. 5, steps
N_R_VALUES = (1, 10, 25, 50, 75)  # Fig. 4, reference frames
