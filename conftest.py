"""pytest, for tests/ and the notebooks alike: the notebooks run with their exercises' reference solutions filled
in (notebooks/solutions/), so every check passes, and in their tiny configuration (TDCR_FAST=1), so the test
command takes minutes. The kernels nbval starts inherit both. Every checked output is one the tiny configuration
prints as the full one does, so the committed outputs (full runs) are compared; `TDCR_FAST=0 pytest notebooks/`
runs the notebooks at full size, as `.ci/run` does after the test command."""
import os

os.environ.setdefault("TDCR_SOLUTIONS", "1")
os.environ.setdefault("TDCR_FAST", "1")

import pytest  # noqa: E402  (the environment above is set before anything imports the package)

SPREAD = ("test_a_first_run_with_every_exercise_left_unfilled_raises_nowhere",)  # tests whose cases run apart


def pytest_collection_modifyitems(items):
    """pytest-xdist's groups (`--dist loadgroup`): a file's tests run together on one worker, as `--dist loadfile`
    runs them (a notebook's cells share one kernel; a module's fixtures are built once), except the cases of the
    tests in SPREAD, each a group of its own. Why: the six unfilled-notebook runs take about two minutes, and on one
    worker they set the test command's wall time."""
    for item in items:
        path, _, rest = item.nodeid.partition("::")
        group = item.nodeid if rest.split("[")[0] in SPREAD else path
        item.add_marker(pytest.mark.xdist_group(group))
