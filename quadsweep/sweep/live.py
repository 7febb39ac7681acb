"""The live progress display of ``sweep run`` on a terminal: a rich table of the running
trials, the best so far and the ETA, redrawn on every event. Without a terminal the sweep
prints one plain line per event instead (right for CI and logs)."""

from __future__ import annotations

from collections import deque
from typing import Protocol


class ProgressState(Protocol):
    """What the sweep's progress callback knows (``quadsweep.sweep.orchestrate``)."""

    def summary(self) -> str: ...

    def running_rows(self) -> list[tuple[str, str, str, str]]:
        """(trial, checkpoint, stl_score, steps/s) of each running trial."""
        ...


class DetachedView:
    """What a :class:`LiveView` becomes when pickled: Ray Tune saves its callbacks with the
    experiment state, and only the driver's own copy draws."""

    def update(self, state: ProgressState, event: str) -> None:
        pass


class LiveView:
    """A rich ``Live`` table; use as a context manager around the sweep."""

    def __reduce__(self):
        return (DetachedView, ())

    def __init__(self, last_events: int = 5):
        from rich.console import Console

        self.console = Console()
        self.events: deque[str] = deque(maxlen=last_events)
        self._live = None

    def __enter__(self) -> LiveView:
        from rich.live import Live

        self._live = Live(console=self.console, auto_refresh=False, transient=False)
        self._live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._live.__exit__(*exc)

    def update(self, state: ProgressState, event: str) -> None:
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        self.events.append(event)
        table = Table(title=state.summary(), title_justify="left", expand=False)
        for name, justify in (
            ("running trial", "left"),
            ("checkpoint", "right"),
            ("stl_score", "right"),
            ("steps/s", "right"),
        ):
            table.add_column(name, justify=justify)
        for row in state.running_rows():
            table.add_row(*row)
        self._live.update(Group(table, Text("\n".join(self.events), style="dim")), refresh=True)
