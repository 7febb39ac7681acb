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
