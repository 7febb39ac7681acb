"""Trace files: CSV (header ``t,<signal>...``; decimal or C99 hex floats) or Parquet."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from quadsweep.errors import InputError


def _number(text: str, column: str, row: int) -> float:
    s = text.strip()
    try:
        if "0x" in s.lower():
            return float.fromhex(s)
        return float(s)
    except ValueError:
        raise InputError(f"column {column}, row {row}: {text!r} is not a number") from None


def read_trace_file(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a trace file by name, ``t`` first; every column is float64."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"trace file {path} does not exist")
    if path.suffix.lower() in (".parquet", ".pq"):
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        columns = {name: table.column(name).to_numpy().astype(np.float64) for name in table.column_names}
    else:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            raise InputError(f"trace file {path}: empty, expected a header line")
        header = [h.strip() for h in rows[0]]
        values: dict[str, list[float]] = {h: [] for h in header}
        for r, row in enumerate(rows[1:], start=1):
            if not row:
                continue
            if len(row) != len(header):
                raise InputError(f"trace file {path}, row {r}: {len(row)} values for {len(header)} columns")
            for h, text in zip(header, row, strict=True):
                values[h].append(_number(text, h, r))
        columns = {h: np.array(v, dtype=np.float64) for h, v in values.items()}
    if "t" not in columns:
        raise InputError(f"trace file {path}: missing column t (columns: {', '.join(columns)})")
    for name, col in columns.items():
        nan = np.flatnonzero(np.isnan(col))
        if nan.size:
            raise InputError(f"trace file {path}: column {name}, row {nan[0] + 1}: value is NaN")
    return {"t": columns.pop("t"), **columns}


def resample_query_breakpoints(path: str | Path, t: np.ndarray) -> dict[str, np.ndarray]:
    """A breakpoint file (``t,query_p,...``) read as right-continuous step functions at times t
    (-inf before the first breakpoint; of equal breakpoint times the later wins)."""
    from quadsweep.stl.signals import resample_breakpoints

    cols = read_trace_file(path)
    bp_t = cols.pop("t")
    if np.any(np.diff(bp_t) < 0):
        bad = int(np.flatnonzero(np.diff(bp_t) < 0)[0]) + 1
        raise InputError(f"breakpoint file {path}: column t, row {bad}: times must not decrease")
    return {name: resample_breakpoints(bp_t, v, t, -math.inf) for name, v in cols.items()}
