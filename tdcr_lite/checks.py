"""Field checks a configuration dataclass runs in `__post_init__`: each refusal names the class, the field and
what was expected, in one line (the command line shows it under the field's option, `config_options`)."""
from __future__ import annotations

import math


def counts(obj, least: dict) -> None:
    """Each {field: least} of obj is an integer (not a bool) >= least."""
    for name, low in least.items():
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{type(obj).__name__}.{name}: expected an integer >= {low}, got {value!r}")


def nonnegative(obj, names) -> None:
    """Each field of obj in names is a finite number >= 0."""
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{type(obj).__name__}.{name}: expected a finite number >= 0, got {value!r}")


def positive(obj, names) -> None:
    """Each field of obj in names is > 0 (after `nonnegative`)."""
    for name in names:
        if getattr(obj, name) <= 0:
            raise ValueError(f"{type(obj).__name__}.{name}: expected a number > 0, got {getattr(obj, name)!r}")
