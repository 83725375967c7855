"""tdcr_lite: reference-augmented learning for tracking control of a tendon-driven continuum robot.

A small, readable reproduction package. The synthetic robot and its data: `robot`, `kinematics`, `so3`,
`actions`, `collect`, `data`, `calibration`. The dynamics surrogate of eq. (1): `surrogate`, `train_surrogate`,
`prediction`. The policy and its BPTT gradient (eq. 5-11): `policy`, `bptt`, `train_policy`. Reference
augmentation (section III): `augmentation`, `widgets`. Evaluation on the robot: `trajectories`, `jacobian`,
`evaluation`. Figures and the main job: `plots`, `reproduce`, `cli`.
"""
__version__ = "0.1.0"
