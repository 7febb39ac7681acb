"""A part of a grid: ``sweep run --only KEY=VALUE`` keeps the points that match, each trial
with the whole grid's id, under the whole grid's scheduler and brackets (the study runs
``grids/paper-fast.yaml`` one bracket at a time this way)."""

from __future__ import annotations

from quadsweep.pipeline.spec import TrialSpec
from quadsweep.sweep.grid import SHAPING_AXES, Grid, GridError


def point_values(spec: TrialSpec) -> dict[str, str]:
    """The values ``--only`` matches a trial on, as the command line spells them. A PID is a
    point of the ``algo`` axis alone: it has no architecture, observation set or training."""
    if spec.is_baseline:
        return {"algo": spec.algo}
    values = {
        "algo": spec.algo,
        "layers": spec.layers_text(),
        "obs": spec.obs,
        "train_condition": spec.train_condition,
        "seed": str(spec.seed),
        "total_steps": str(spec.total_steps),
    }
    for key in SHAPING_AXES:
        values[key] = str(getattr(spec, key))
    return values


def parse_only(entries: list[str]) -> dict[str, set[str]]:
    """``--only KEY=VALUE[,VALUE...]`` options into key -> accepted values (a key given twice
    accepts either's values)."""
    selection: dict[str, set[str]] = {}
    for entry in entries:
        key, sep, values = entry.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise GridError(f"--only: expected KEY=VALUE[,VALUE...], got {entry!r}")
        selection.setdefault(key.strip(), set()).update(v.strip() for v in values.split(","))
    return selection


def select_points(grid: Grid, entries: list[str]) -> Grid:
    """The part of ``grid`` whose points match every ``--only`` key (a key matches any of its
    values). Each trial keeps the whole grid's id, and the part keeps the grid's scheduler and
    brackets: a bracket trained alone is the same trials under the same rule as inside the
    whole grid (its start order too: :func:`quadsweep.sweep.orchestrate.scheduling_order`)."""
    if not entries:
        return grid
    selection = parse_only(entries)
    values: dict[str, list[str]] = {}  # key -> the grid's values, in the grid's order
    for spec in grid.all_trials:
        for key, value in point_values(spec).items():
            if value not in values.setdefault(key, []):
                values[key].append(value)
    # The keys worth naming are the ones the grid varies, and algo.
    keys = [k for k, v in values.items() if k == "algo" or len(v) > 1]
    for key, wanted in selection.items():
        if key not in values:
            raise GridError(f"--only {key}: unknown key; expected one of {', '.join(keys)}")
        unknown = sorted(wanted - set(values[key]))
        if unknown:
            expected = ", ".join(values[key])
            raise GridError(f"--only {key}={unknown[0]}: not a value of the grid; expected one of {expected}")

    def chosen(spec: TrialSpec) -> bool:
        point = point_values(spec)
        return all(point.get(key) in wanted for key, wanted in selection.items())

    trials = tuple(s for s in grid.trials if chosen(s))
    baselines = tuple(s for s in grid.baselines if chosen(s))
    if not trials and not baselines:
        given = " ".join(f"--only {k}={','.join(sorted(v))}" for k, v in selection.items())
        raise GridError(f"{given}: no point of the grid has all of these values")
    return Grid(grid.name, trials, baselines, grid.resources, grid.tune, grid.search_space)
