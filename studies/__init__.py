"""Studies beside the package: questions this reproduction answers beyond the paper's tables and figures.

Each study imports `tdcr_lite`; `tdcr_lite` never imports a study. Their commands (`commands.py`) are entry points
of `tdcr_lite.cli.COMMANDS_GROUP` (pyproject.toml), so `tdcr-lite <command>` runs them:
- `seeds` (`tdcr-lite seeds`): Table I's rows over training seeds, with intervals; `breakdown`: where augmentation
  pays, path by path.
- `heldout` (`tdcr-lite heldout`): Table I on a held-out family of 21 paths.
- `diversity` (`tdcr-lite diversity`): the headline pair trained on narrower datasets.
- `tuning` (`tdcr-lite tune-policy`): the one-seed screens of alpha, N_p, beta and the augmentation.
- `seed_tuning` (`tdcr-lite seed-tuning`): alpha and beta chosen over three training seeds.
- `oracle_floor` (`tdcr-lite oracle`): the floor (MPPI through exact copies of the true robot, privileged) and the
  same planner through the learned surrogate; its planners are `mpc` and `oracle`.
"""
