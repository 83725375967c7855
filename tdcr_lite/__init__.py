"""tdcr_lite: reference-augmented learning for tracking control of a tendon-driven continuum robot.

A small, readable reproduction package: a synthetic three-section TDCR (the ground truth), its data,
and (in later modules) the surrogate, the augmentation, the BPTT policy and the Jacobian baseline.
"""
__version__ = "0.1.0"
