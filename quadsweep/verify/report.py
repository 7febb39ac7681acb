"""``sweep verify`` as one call: every clause of the attitude spec bounded from below over a
box of episodes (:func:`quadsweep.verify.verify.verify`), beside the sampled trajectories
held against the enclosure and, if asked, the worst case a falsification finds in the box."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple

from quadsweep.env.rollout import Trace
from quadsweep.errors import InputError
from quadsweep.pipeline.box import Box, load_box
from quadsweep.verify.verify import Verification, escapes, falsify_box, simulate, target_of, tube_width_ratios
from quadsweep.verify.verify import verify as bound_margins


class VerifyReport(NamedTuple):
    """A finished verification: the box, the bounds per clause and what the samples say."""

    controller: str
    box: Box
    result: Verification
    trace: Trace  # the sampled trajectories
    clauses: dict[str, dict]
    ratios: dict[str, float]  # tube width at the horizon over the sampled spread, per axis
    escaped: int

    def summary(self) -> dict:
        """What ``sweep verify --json`` prints."""
        return {
            "controller": self.controller,
            "box": self.box.to_dict(),
            "clauses": self.clauses,
            "seconds": self.result.seconds,
            "parts": len(self.result.parts),
            "tube_width_over_spread": self.ratios,
            "samples": len(self.trace.state),
            "escaped_samples": self.escaped,
        }

    def lines(self, box_name: str) -> list[str]:
        """What ``sweep verify`` prints."""
        b, found = self.box, any("falsify_worst" in c for c in self.clauses.values())
        lines = [
            f"{self.controller} on {box_name} ({b.condition}, model {b.model}, {b.horizon:g} s): "
            f"{len(self.result.parts)} part(s) in {self.result.seconds:.1f} s",
            f"  {'clause':<14}{'lower bound':>14}{'verdict':>11}{'share':>8}"
            + ("  falsify worst" if found else ""),
        ]
        for key, c in self.clauses.items():
            worst = f"{c['falsify_worst']:15.6f}" if "falsify_worst" in c else ""
            lower = f"{c['lower']:14.6f}" if c["lower"] is not None else f"{'lost':>14}"
            lines.append(f"  {key:<14}{lower}{c['verdict']:>11}{c['verified_share']:8.1%}{worst}")
        if self.result.enclosure is None:
            lines.append(
                "  the whole box's enclosure was lost (it grew until a division met 0): a smaller box,"
            )
            lines.append("  or --split, may hold")
            return lines
        lines.append(
            "  tube width at the horizon over the sampled spread: "
            + ", ".join(f"{a} {r:.2f}" for a, r in self.ratios.items())
            + f" ({len(self.trace.state)} trajectories, every sample inside)"
        )
        return lines

    def write(self, out: Path, title: str) -> None:
        """The enclosure (``tube.parquet``) and its figure against the samples (``tube.png``)."""
        from quadsweep.verify.tube import tube_figure, write_tube

        if self.result.enclosure is None:
            raise InputError(
                f"--out: the whole box's enclosure was lost, so there is no tube to write to {out}"
            )
        out.mkdir(parents=True, exist_ok=True)
        write_tube(self.result.enclosure, out / "tube.parquet")
        tube_figure(self.result.enclosure, self.trace, self.box, out / "tube.png", title)


def verify_controller(
    controller: str,
    box: Path,
    *,
    split: int = 1,
    horizon: float | None = None,
    falsify: int | None = None,
    samples: int = 10000,
    obs: str | None = None,
    train_condition: str | None = None,
    model: str | None = None,
) -> VerifyReport:
    """Bound every clause from below over ``box`` (split into at most ``split`` parts), hold
    ``samples`` simulated trajectories against the enclosure, and search the box with
    ``falsify`` candidates per clause if given."""
    target, preset = target_of(controller, obs, train_condition, model)
    the_box = load_box(box, preset)
    if horizon is not None and horizon < the_box.horizon - 1e-9:
        raise InputError(
            f"--horizon: {horizon:g} s; the plateau's window needs at least {the_box.horizon:g} s"
        )
    if samples < 1:
        raise InputError(f"--samples: {samples}; expected at least 1")
    if horizon is not None:
        the_box = the_box._replace(horizon_s=horizon)
    result = bound_margins(target, the_box, split)
    trace = simulate(target, the_box, the_box.sample(samples))
    found = falsify_box(target, the_box, falsify) if falsify else {}
    whole = result.enclosure  # None: the whole box's enclosure was lost (parts may hold)
    clauses = {
        key: {
            "lower": lower if math.isfinite(lower) else None,  # None: no part's enclosure held
            "verdict": "verified" if lower > 0 else "unknown",
            "verified_share": result.verified_share[key],
            **({"falsify_worst": found[key]} if key in found else {}),
        }
        for key, lower in result.bounds.items()
    }
    ratios = tube_width_ratios(whole, trace) if whole is not None else {}
    report = VerifyReport(
        controller, the_box, result, trace, clauses, ratios, escapes(whole, trace) if whole is not None else 0
    )
    if report.escaped:  # never, for a sound enclosure: a bug, with its figures
        raise RuntimeError(
            f"{report.escaped} simulated samples lie outside the enclosure: {json.dumps(report.summary())}"
        )
    return report
