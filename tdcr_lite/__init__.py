"""tdcr_lite: reference-augmented learning for tracking control of a tendon-driven continuum robot.

Three parts. The method (this package's modules): the synthetic robot and its data (`robot`, `kinematics`,
`so3`, `actions`, `collect`, `data`, `calibration`), the dynamics surrogate of eq. (1) (`surrogate`,
`train_surrogate`, `prediction`), the policy, its BPTT training and its deployment on the robot (eq. 5-10:
`policy`, `bptt`, `train_policy`, `deployment`), reference augmentation (section III: `augmentation`), evaluation
on the robot (`trajectories`, `jacobian`, `evaluation`), figures and files (`plots`, `checkpoint`, `atomic`), and the command line (`cli`). The paper's
reproduction (`tdcr_lite.paper`: the shipped configuration, Table I, Fig. 2-5, tuning, the main job) and the
course's tools (`tdcr_lite.course`) are built on it; the method never imports either.
"""
__version__ = "0.1.0"
