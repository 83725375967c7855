"""Studies beside the package: questions this reproduction answers beyond the paper's tables and figures.

Each study imports `tdcr_lite`; `tdcr_lite` never imports a study. A study with a command registers it as an
entry point of `tdcr_lite.cli.COMMANDS_GROUP` (pyproject.toml), so `tdcr-lite <command>` runs it:
- `oracle_floor`: the floor (MPPI through exact copies of the true robot, privileged) and the same planner through
  the learned surrogate (`tdcr-lite oracle`); its planners are `mpc` and `oracle`.
"""
