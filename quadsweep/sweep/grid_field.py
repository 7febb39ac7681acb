"""One grid.yaml field's entry (:class:`GridField`), the helpers that spell its default and
allowed values, and the constants of the ``tune:`` block that both the field table and the
parser check against."""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

NO_BAD = object()  # a field whose every value of its type is accepted


class GridField(NamedTuple):
    path: str
    type: str
    description: str
    default: str = "required"
    allowed: str = ""
    bad: Any = NO_BAD
    context: dict[str, Any] = {}  # other keys the bad example needs (path -> value)
    to: str = ""  # "trial", "vehicle" or "" (the parser's own)


def default_of(cls, name: str) -> str:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    value = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return "[" + ", ".join(getattr(v, "name", str(v)) for v in value) + "]"
    return str(value)


def one_of(values) -> str:
    return ", ".join(f"`{v}`" for v in values)


# The values the parser checks the tune block and distributions against (quadsweep.sweep.grid).
SCHEDULERS = ("none", "asha", "median")
SEARCHES = ("none", "optuna")
DISTRIBUTIONS = ("loguniform", "uniform", "randint", "choice")
BRACKET_FIELDS = ("algo", "train_condition", "obs", "backend")
