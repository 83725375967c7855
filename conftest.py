"""pytest, for tests/ and the notebooks alike: the notebooks run with their exercises' reference solutions filled
in (notebooks/solutions/), so every check passes, and in their tiny configuration (TDCR_FAST=1), so the test
command takes minutes. The kernels nbval starts inherit both. Every checked output is one the tiny configuration
prints as the full one does, so the committed outputs (full runs) are compared; `TDCR_FAST=0 pytest notebooks/`
runs the notebooks at full size, as `.ci/run` does after the test command."""
import os

os.environ.setdefault("TDCR_SOLUTIONS", "1")
os.environ.setdefault("TDCR_FAST", "1")
