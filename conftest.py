"""pytest, for tests/ and the notebooks alike: the notebooks run with their exercises' reference solutions filled
in (notebooks/solutions/), so every check passes; the kernels nbval starts inherit this."""
import os

os.environ.setdefault("TDCR_SOLUTIONS", "1")
