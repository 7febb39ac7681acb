"""How CLI commands report bad input: one line on stderr, no traceback, a non-zero exit.

Bad input is an exception whose class says so (``bad_input = True``: every layer's
``errors.InputError``, and a full disk, ``store.atomic.DiskFull``, with its own exit code);
anything else is a bug and keeps its traceback. Checking the
marker, not the classes, keeps this module free of library imports (the CLI starts fast).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

import typer

F = TypeVar("F", bound=Callable)

EXIT_BAD_INPUT = 2


def reports_bad_input(fn: F) -> F:
    """Turn bad input raised by the library into a clean exit; a bug keeps its traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            if not getattr(exc, "bad_input", False):
                raise
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(getattr(exc, "exit_code", EXIT_BAD_INPUT)) from None

    return wrapper  # type: ignore[return-value]
