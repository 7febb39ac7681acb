"""A controller's worst case, as one call and as a file: :func:`search_worst_case` resolves
what a user names (a controller, a query class or a box, a condition) into a search space,
runs the falsification (:func:`quadsweep.pipeline.falsify.falsify`) and returns its
report, which writes the worst case's file (:mod:`quadsweep.pipeline.worst_case_file`).
``sweep falsify`` is this module and a figure."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from quadsweep.errors import InputError
from quadsweep.pipeline.box import load_box
from quadsweep.pipeline.falsify import (
    BoxSearch,
    Falsification,
    SearchSpace,
    falsify,
    search_space,
)
from quadsweep.pipeline.named_controller import resolve_controller, trained_model
from quadsweep.pipeline.worst_case_file import worst_case_dict, write_worst_case
from quadsweep.stl.observers import CLAUSES


def parse_range(text: str | None, field: str) -> tuple[float, float] | None:
    """``LO,HI`` as two numbers; None stays None."""
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{field}: expected LO,HI (two numbers), got {text!r}") from None
    return lo, hi


class WorstCaseSearch(NamedTuple):
    """A finished search: what was searched (``about``), where, and what it found."""

    about: dict  # controller, optimizer, budget, seed, objective (and the box, if any)
    space: SearchSpace | BoxSearch
    result: Falsification

    @property
    def condition(self) -> str:
        return self.space.condition

    def figures(self) -> dict:
        res = self.result
        return {
            "robustness": res.worst_value,
            "margins": {
                a: dict(zip(CLAUSES, map(float, res.worst_margins[i]), strict=True))
                for i, a in enumerate("pqr")
            },
            "worst_axis": "pqr"[res.worst_axis],
            "worst_clause": CLAUSES[res.worst_clause],
            "tried": res.tried,
            "violating": res.violating,
            "search_s": res.search_s,
        }

    def summary(self, out: Path) -> dict:
        """What ``sweep falsify --json`` prints."""
        return {**self.about, "condition": self.condition, "severity": self.space.severity, **self.figures(),
                "out": str(out)}  # fmt: skip

    def lines(self, out: Path) -> list[str]:
        """What ``sweep falsify`` prints."""
        res, who = self.result, self.about["controller"]
        lines = [
            f"{who} under {self.condition} (severity {self.space.severity:g}): {res.tried} candidates "
            f"({self.about['optimizer']}, seed {self.about['seed']}) in {res.search_s:.1f} s; "
            f"{res.violating} violate the spec",
            f"  worst robustness {res.worst_value:.6f} rad/s: {CLAUSES[res.worst_clause]} on "
            f"{'pqr'[res.worst_axis]}",
            "  axis " + "".join(f"{c:>12}" for c in CLAUSES),
            *(f"  {a:<5}" + "".join(f"{m:12.6f}" for m in res.worst_margins[i]) for i, a in enumerate("pqr")),
            f"  {out / 'worst_case.json'} (sweep evaluate --controller {who} --query-file ...)",
            f"  {out / 'worst_case.png'}",
        ]
        return lines

    def write(self, out: Path) -> Path:
        """``out/worst_case.json``: the worst episode with what found it."""
        out.mkdir(parents=True, exist_ok=True)
        path = out / "worst_case.json"
        write_worst_case(path, worst_case_dict(self.space, self.result.worst, **self.about, **self.figures()))
        return path


def search_worst_case(
    controller: str,
    *,
    condition: str = "nominal",
    severity: float | None = None,
    query_class: str = "easy",
    amplitude: tuple[float, float] | None = None,
    duration: tuple[float, float] | None = None,
    min_step: float | None = None,
    budget: int = 2000,
    optimizer: str = "cma",
    objective: str = "all",
    seed: int = 0,
    model: str = "paper",
    stl_preset: str = "published",
    obs: str | None = None,
    train_condition: str | None = None,
    box: Path | None = None,
) -> WorstCaseSearch:
    """Search ``budget`` candidate episodes for ``controller``'s lowest robustness of the spec:
    over a query class (narrowed by ``amplitude`` and ``duration``) and the condition's
    disturbances, or inside ``box`` (its states, step and condition)."""
    model = trained_model(controller, model)
    if condition == "nominal" and severity is not None:
        raise InputError(
            "severity: nominal has no disturbance to search; give --condition wind or motor_failure"
        )
    if box is not None:
        narrowing = {
            "--amplitude": amplitude,
            "--duration": duration,
            "--severity": severity,
            "--min-step": min_step,
        }
        given = [name for name, value in narrowing.items() if value is not None]
        if given or condition != "nominal" or query_class != "easy":
            named = ", ".join(given) or "--condition or --query-class"
            raise InputError(f"--box: gives the query and the condition itself; expected no {named}")
        space = BoxSearch(load_box(box, model))
    else:
        space = search_space(query_class, condition, severity, model, amplitude, duration, min_step=min_step)
    ctl = resolve_controller(controller, obs, train_condition, model)
    result = falsify(ctl, space, budget, optimizer, seed, objective, stl_preset)
    about = {
        **({"box": space.box.to_dict()} if box is not None else {}),
        "controller": controller,
        "optimizer": optimizer,
        "budget": budget,
        "seed": seed,
        "objective": objective,
    }
    return WorstCaseSearch(about, space, result)
