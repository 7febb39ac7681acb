"""A verification's tube on disk: its samples as Parquet (``t``, then ``lo_<state>`` and
``hi_<state>`` for every state), and a figure of the rates' tubes with simulated
trajectories of the box drawn inside them."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from matplotlib.figure import Figure

from quadsweep.env.params import STATE_FIELDS
from quadsweep.env.rollout import Trace
from quadsweep.pipeline.box import AXES, Box
from quadsweep.store.atomic import write_parquet
from quadsweep.verify.closed_loop import Enclosure


def write_tube(enc: Enclosure, path: Path) -> None:
    columns = {"t": enc.t}
    for i, name in enumerate(STATE_FIELDS):
        columns[f"lo_{name}"] = enc.lo[:, i]
        columns[f"hi_{name}"] = enc.hi[:, i]
    write_parquet(pa.table(columns), path)


def tube_figure(enc: Enclosure, trace: Trace, box: Box, path: Path, title: str, drawn: int = 100) -> Path:
    """Each rate's tube (shaded), its query, and ``drawn`` of the simulated trajectories."""
    fig = Figure(figsize=(10, 7))
    axes = fig.subplots(3, 1, sharex=True)
    n = len(enc.t)
    for a, (ax, name) in enumerate(zip(axes, AXES, strict=True)):
        i = 7 + a
        ax.fill_between(enc.t, enc.lo[:, i], enc.hi[:, i], color="tab:blue", alpha=0.25, lw=0, label="tube")
        for k in range(min(drawn, len(trace.state))):
            ax.plot(enc.t, trace.state[k, :n, i], color="black", lw=0.4, alpha=0.4)
        ax.step(enc.t, trace.query[0, :n, a], where="post", color="tab:red", lw=1.0, label="query")
        ax.axvline(box.plateau_start, color="grey", ls=":", lw=0.8)
        ax.set_ylabel(f"{name} (rad/s)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path
