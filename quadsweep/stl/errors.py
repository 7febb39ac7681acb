"""Bad input to the stl/ layer: a user's mistake, reported in one line without a traceback.

Anything else this layer raises is a bug and keeps its traceback. The class carries
``bad_input = True``, the marker the CLI recognises (``quadsweep.cli.errors``), so that the layers
need not share a module.
"""

from __future__ import annotations


class InputError(ValueError):
    """A field, value or file the user gave is wrong; the message names it."""

    bad_input = True
