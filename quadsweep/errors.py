"""Bad input to the pipelines/, sweep/ and dashboards/ layers: a user's mistake, reported in
one line without a traceback.

Anything else this layer raises is a bug and keeps its traceback. The class carries
``bad_input = True``, the marker the CLI recognises (``quadsweep.cli.errors``), so that the layers
need not share a module.
"""

from __future__ import annotations


class InputError(ValueError):
    """A field, value or file the user gave is wrong; the message names it."""

    bad_input = True


def input_errors() -> tuple[type[Exception], ...]:
    """Every layer's bad-input class, for code that re-words a lower layer's message."""
    from quadsweep.env.errors import InputError as EnvInputError
    from quadsweep.stl.errors import InputError as StlInputError

    return (InputError, EnvInputError, StlInputError)


def expect_int(value, path: str, low: int | None = None, expected: str | None = None) -> int:
    """``value`` as an integer (not a bool) of at least ``low``; else bad input naming ``path``."""
    if isinstance(value, bool) or not isinstance(value, int) or (low is not None and value < low):
        default = "an integer" if low is None else f"an integer >= {low}"
        default = "a positive integer" if low == 1 else default
        raise InputError(f"{path}: expected {expected or default}, got {value!r}")
    return value


def expect_number(value, path: str, low: float | None = None, expected: str | None = None) -> float:
    """``value`` as a finite number (not a bool) of at least ``low``; else bad input naming ``path``."""
    ok = not isinstance(value, bool) and isinstance(value, int | float) and value == value
    if not ok or (low is not None and not value >= low) or value in (float("inf"), float("-inf")):
        default = "a number" if low is None else f"a number >= {low:g}"
        raise InputError(f"{path}: expected {expected or default}, got {value!r}")
    return float(value)


def expect_one_of(value, path: str, allowed, what: str = "value"):
    """``value`` if it is among ``allowed``; else bad input naming ``path`` and the choices."""
    if value not in allowed:
        raise InputError(f"{path}: unknown {what} {value!r}; expected one of {', '.join(map(str, allowed))}")
    return value
