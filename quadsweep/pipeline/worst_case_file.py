"""The worst case as a file: one episode (its query breakpoints per axis, initial state and
disturbance) with what found it, the file that ``sweep evaluate --query-file`` replays and a
trial's falsification row carries (``worst_case_json``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from quadsweep.env.conditions import check_condition
from quadsweep.env.controllers import Controller
from quadsweep.env.disturbances import GustSchedule
from quadsweep.env.params import check_failure_factor, get_preset
from quadsweep.env.queries import Breakpoints, get_query_class, narrowed
from quadsweep.errors import InputError
from quadsweep.pipeline.falsify import WORST_CASE_VERSION, Candidate, Judged, SearchSpace, judge
from quadsweep.store.results import write_text_atomic


def worst_case_dict(space: SearchSpace, cand: Candidate, **about) -> dict:
    """A JSON-ready description of one episode: its query breakpoints per axis, initial
    state and disturbance; ``about`` (controller, objective, figures) rides along."""
    g = cand.gusts
    return {
        "version": WORST_CASE_VERSION,
        "model": space.model,
        "condition": space.condition,
        "severity": space.severity,
        "horizon_s": space.horizon_s,
        "query_class": space.query_class.name,
        "amplitude": list(space.query_class.amplitude),  # the search's ranges, within the class
        "duration": list(space.query_class.duration),
        "min_step": space.min_step,
        "query": {
            axis: {"times": bp.times.tolist(), "values": bp.values.tolist()}
            for axis, bp in zip("pqr", cand.breakpoints, strict=True)
        },
        "initial_state": [float(v) for v in cand.initial_state],
        "failure_factor": cand.failure_factor,
        "gusts": None
        if g is None
        else {
            "sampler": g.sampler,
            "starts": g.starts.tolist(),
            "lengths": g.lengths.tolist(),
            "peaks": g.peaks.tolist(),
            "directions": g.directions.tolist(),
        },
        **about,
    }


def write_worst_case(path: Path, data: dict) -> None:
    """Written to a temporary name and renamed: a reader never sees half a file."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def _array(data: dict, key: str, shape: tuple[int | None, ...], field: str) -> np.ndarray:
    try:
        value = np.asarray(data[key], dtype=np.float64)
    except KeyError:
        raise InputError(f"{field}: missing") from None
    except (TypeError, ValueError):
        raise InputError(f"{field}: expected numbers, got {data[key]!r:.60}") from None
    if value.ndim != len(shape) or any(
        s is not None and s != n for s, n in zip(shape, value.shape, strict=True)
    ):
        want = "[" + ", ".join("N" if s is None else str(s) for s in shape) + "]"
        raise InputError(f"{field}: expected shape {want}, got {list(value.shape)}")
    if not np.all(np.isfinite(value)):
        raise InputError(f"{field}: expected finite numbers")
    return value


def read_worst_case(path: Path) -> tuple[SearchSpace, Candidate]:
    """A worst-case file back as (space, candidate); an error naming the field otherwise."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"--query-file {path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"--query-file {path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    return parse_worst_case(data)


def parse_worst_case(data: dict) -> tuple[SearchSpace, Candidate]:
    """A worst case's mapping (:func:`worst_case_dict`) as (space, candidate)."""
    if not isinstance(data, dict) or not isinstance(data.get("query"), dict):
        raise InputError("query: expected a mapping of axes p, q, r")
    horizon = float(data.get("horizon_s", 20.0))
    bps = []
    for axis in "pqr":
        q = data["query"].get(axis)
        if not isinstance(q, dict):
            raise InputError(f"query.{axis}: missing; expected times and values")
        times = _array(q, "times", (None,), f"query.{axis}.times")
        values = _array(q, "values", (times.size,), f"query.{axis}.values")
        if times.size == 0 or times[0] != 0.0 or np.any(np.diff(times) <= 0) or times[-1] >= horizon:
            raise InputError(
                f"query.{axis}.times: expected increasing times from 0, below the horizon {horizon:g} s"
            )
        bps.append(Breakpoints(times, values))
    x0 = _array(data, "initial_state", (10,), "initial_state")
    condition = check_condition(str(data.get("condition", "nominal")))
    model = str(data.get("model", "paper"))
    get_preset(model)
    factor = float(data.get("failure_factor", 1.0))
    gusts = None
    if data.get("gusts") is not None:
        g = data["gusts"]
        if not isinstance(g, dict):
            raise InputError("gusts: expected a mapping of starts, lengths, peaks, directions")
        starts = _array(g, "starts", (None,), "gusts.starts")
        gusts = GustSchedule(
            starts,
            _array(g, "lengths", (starts.size,), "gusts.lengths"),
            _array(g, "peaks", (starts.size,), "gusts.peaks"),
            _array(g, "directions", (starts.size, 3), "gusts.directions"),
            str(g.get("sampler", get_preset(model).gust_sampler)),
        )
    cls = get_query_class(str(data.get("query_class", "easy")))
    ranges = {k: tuple(_array(data, k, (2,), k)) if k in data else None for k in ("amplitude", "duration")}
    space = SearchSpace(
        narrowed(cls, ranges["amplitude"], ranges["duration"]),
        condition,
        float(data.get("severity", 0.0)),
        model,
        horizon,
        float(data.get("min_step", 0.0)),
    )
    return space, Candidate(x0, tuple(bps), check_failure_factor(factor), gusts)  # type: ignore[arg-type]


def replay(controller: Controller, path: Path, stl_preset: str = "published") -> tuple[SearchSpace, Judged]:
    """Judge a worst-case file's episode again (alone, as the search's report did)."""
    space, cand = read_worst_case(path)
    return space, judge(controller, space, [cand], stl_preset)
