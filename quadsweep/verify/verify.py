"""``sweep verify``: sound lower bounds on a closed loop's clause margins over a box, beside
the worst case a falsification finds in the same box: the true worst lies between them.

| step | what |
|---|---|
| enclose | the box's every trajectory, sample by sample (:mod:`quadsweep.verify.closed_loop`) |
| bound | each clause's margin from below (:mod:`quadsweep.verify.margins`): verified when positive |
| split | ``--split N``: bisect the largest part not yet settled across the coordinate that |
| | weighs most in its enclosed rates (or, lost, spreads its simulated rates most), until |
| | every part is settled or N parts are spent |
| check | simulate sampled trajectories of the box and hold them against the enclosure |

A part is settled for a clause when the clause is verified there, or when the trajectory
from the part's centre violates it (splitting cannot verify a clause that a point of the
part breaks: that is falsification's to show, not a verifier's). A part whose enclosure is
lost (it grew until a division met 0) bounds nothing: its clauses are unknown, and it is
split like any other.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quadsweep.env.params import SUBSTEPS
from quadsweep.env.params import StateIndex as SI
from quadsweep.env.rollout import Disturbances, Trace, rollout
from quadsweep.errors import InputError
from quadsweep.pipeline.box import AXES, Box
from quadsweep.stl.observers import CLAUSES, plateau_margins
from quadsweep.verify.affine import EnclosureLost
from quadsweep.verify.closed_loop import SOUND, Enclosure, Loop, NetworkLoop, Ops, PidLoop, enclose
from quadsweep.verify.margins import ClauseBound, clause_bounds

MakeLoop = Callable[..., Loop]


class Target(NamedTuple):
    """What is verified: the enclosed loop, and its concrete twin for simulations."""

    name: str
    make_loop: MakeLoop
    controller: Callable[[], object]  # a fresh quadsweep.env.controllers.Controller


def target_of(
    source: str, obs: str | None, train_condition: str | None, model: str | None
) -> tuple[Target, str]:
    """``pid1``, ``pid2`` or a checkpoint zip (read without unpickling), and the model preset
    to verify on (a checkpoint's trial's unless given)."""
    from quadsweep.env.pid import make_controller
    from quadsweep.env.policy import PolicyController

    if source in ("pid1", "pid2"):
        return Target(
            source, lambda sym, ops: PidLoop(source, sym, ops), lambda: make_controller(source)
        ), model or "paper"
    from quadsweep.pipeline.checkpoint import read_checkpoint
    from quadsweep.pipeline.spec import TrialSpec

    ck = read_checkpoint(Path(source))
    spec = TrialSpec.from_stored(ck.spec) if ck.spec else None
    obs_set = obs or (spec.obs if spec else "err3")
    condition = train_condition or (spec.train_condition if spec else "nominal")
    preset = model or (spec.model if spec else "paper")
    if spec is not None and spec.allocation != "mixer":
        raise InputError(
            f"controller {source}: allocation {spec.allocation!r}; the verifier encloses the plain mixer"
        )

    def make_loop(sym, ops):
        return NetworkLoop(ck.actor, obs_set, condition, sym, ops)

    def controller():
        return PolicyController(ck.actor, obs_set, condition, model=preset)

    return Target(source, make_loop, controller), preset


def simulate(target: Target, box: Box, points: np.ndarray) -> Trace:
    """The project's own batch rollout of the box's episodes at ``points`` of its unit cube."""
    n = len(points)
    x0, amplitude, factor = np.empty((n, 10)), np.empty((n, 3)), np.empty(n)
    for i, u in enumerate(points):
        x0[i], amplitude[i], factor[i] = box.decode(u)
    queries = box.queries(amplitude)
    k = queries.shape[1]
    dist = Disturbances(x0, factor, np.zeros((n, k * SUBSTEPS, 3)), np.zeros((n, k, 4)))
    return rollout(
        target.controller(), queries, box.condition, box.model, horizon=box.horizon, disturbances=dist
    )


def sampled_margins(trace: Trace, stl_preset: str = "published") -> np.ndarray:
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)
    return plateau_margins(trace.t, rates, trace.query, stl_preset)


class Part(NamedTuple):
    box: Box
    bounds: list[ClauseBound]
    refuted: set[str]  # clauses (axis.clause) the part's centre trajectory violates
    volume: float
    cut: int  # the coordinate a bisection of the part cuts (:func:`_cut`)


class Verification(NamedTuple):
    box: Box
    bounds: dict[str, float]  # axis.clause -> the lowest bound over the parts
    verified_share: dict[str, float]  # axis.clause -> share of the box's volume verified
    parts: list[Part]
    enclosure: Enclosure | None  # of the whole box (the tube a figure draws); None: lost
    seconds: float


def _volume(box: Box, reference: Box) -> float:
    """The part's share of the reference box (over the coordinates that vary)."""
    share = 1.0
    for (_, lo, hi), (_, rlo, rhi) in zip(box.coordinates(), reference.coordinates(), strict=True):
        if rhi > rlo:
            share *= (hi - lo) / (rhi - rlo)
    return share


def _key(b: ClauseBound) -> str:
    return f"{b.axis}.{b.clause}"


def _evaluate(
    target: Target, box: Box, reference: Box, ops: Ops, stl_preset: str
) -> tuple[Part, Enclosure | None]:
    """A part's bounds; a part whose enclosure is lost bounds nothing (-inf: unknown)."""
    try:
        enc = enclose(target.make_loop, box, ops)
        bounds = clause_bounds(enc, box, stl_preset)
    except EnclosureLost:
        enc = None
        bounds = [ClauseBound(AXES[a], c, -math.inf) for a in box.stepped_axes for c in CLAUSES]
    centre = sampled_margins(simulate(target, box, np.full((1, len(box.coordinates())), 0.5)), stl_preset)[0]
    refuted = {
        _key(b) for b in bounds if centre[AXES.index(b.axis), CLAUSES.index(b.clause)] < 0 and b.lower <= 0
    }
    return Part(box, bounds, refuted, _volume(box, reference), _cut(target, box, enc)), enc


def _spread(target: Target, box: Box) -> list[float]:
    """Per coordinate, how far apart the rates end up from its two ends (the others at the
    centre): the largest difference over the samples, simulated; 0 for a point."""
    coords = box.coordinates()
    varying = [i for i, (_, lo, hi) in enumerate(coords) if hi > lo]
    points = np.full((2 * len(varying), len(coords)), 0.5)
    for n, i in enumerate(varying):
        points[2 * n, i], points[2 * n + 1, i] = 0.0, 1.0
    trace = simulate(target, box, points)
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)
    spread = [0.0] * len(coords)
    for n, i in enumerate(varying):
        spread[i] = float(np.abs(rates[2 * n] - rates[2 * n + 1]).max())
    return spread


def _cut(target: Target, box: Box, enc: Enclosure | None) -> int:
    """The coordinate to cut: the one whose symbol weighs most in the enclosed rates of the
    stepped axes (the first symbols are the box's varying coordinates, in order); where the
    enclosure was lost, the one that spreads the simulated rates most (:func:`_spread`)."""
    coords = box.coordinates()
    varying = [i for i, (_, lo, hi) in enumerate(coords) if hi > lo]
    if enc is None:
        return int(np.argmax(_spread(target, box)))
    weight = np.zeros(len(varying))
    for rates in enc.rates:
        for a in box.stepped_axes:
            weight = np.maximum(weight, np.abs(rates[a].g[: len(varying)]))
    return varying[int(np.argmax(weight))]


def _bisect(part: Part) -> tuple[Box, Box]:
    """Two halves of a part across its coordinate to cut."""
    box, i = part.box, part.cut
    coords = box.coordinates()
    ranges = [(lo, hi) for _, lo, hi in coords]
    lo, hi = ranges[i]
    mid = 0.5 * lo + 0.5 * hi
    left, right = list(ranges), list(ranges)
    left[i], right[i] = (lo, mid), (mid, hi)
    return box.with_ranges(left), box.with_ranges(right)


def verify(
    target: Target, box: Box, split: int = 1, ops: Ops = SOUND, stl_preset: str = "published"
) -> Verification:
    """Bound every clause over ``box`` (splitting into at most ``split`` parts)."""
    if split < 1:
        raise InputError(f"--split: {split}; expected at least 1 part")
    t0 = time.perf_counter()
    first, whole = _evaluate(target, box, box, ops, stl_preset)
    parts = [first]
    keys = [_key(b) for b in first.bounds]

    def unsettled(part: Part) -> bool:
        return any(b.lower <= 0 and _key(b) not in part.refuted for b in part.bounds)

    while len(parts) < split:
        open_parts = [p for p in parts if unsettled(p)]
        if not open_parts:
            break
        widest = max(open_parts, key=lambda p: p.volume)
        parts.remove(widest)
        for half in _bisect(widest):
            parts.append(_evaluate(target, half, box, ops, stl_preset)[0])
    bounds = {k: min(b.lower for p in parts for b in p.bounds if _key(b) == k) for k in keys}
    share = {k: sum(p.volume for p in parts for b in p.bounds if _key(b) == k and b.lower > 0) for k in keys}
    return Verification(box, bounds, share, parts, whole, time.perf_counter() - t0)


def falsify_box(
    target: Target, box: Box, budget: int, seed: int = 0, stl_preset: str = "published"
) -> dict[str, float]:
    """``sweep falsify --box``'s search, once per clause: the lowest margin it finds of each
    axis and clause inside the box (an upper bound of the true worst)."""
    from quadsweep.pipeline.falsify import BoxSearch, decode, judge, make_optimizer, objective_of

    space = BoxSearch(box)
    controller = target.controller()
    worst = np.full((3, 3), math.inf)
    for clause in CLAUSES:
        opt = make_optimizer("cma", space.dims, seed)
        tried = 0
        while tried < budget:
            points = opt.ask(budget - tried)
            margins = judge(controller, space, [decode(space, u) for u in points], stl_preset).margins
            worst = np.minimum(worst, margins.min(axis=0))
            opt.tell(points, objective_of(margins, clause))
            tried += len(points)
    return {f"{AXES[a]}.{c}": float(worst[a, i]) for a in box.stepped_axes for i, c in enumerate(CLAUSES)}


def tube_width_ratios(enc: Enclosure, trace: Trace) -> dict[str, float]:
    """Per rate: the tube's width at the horizon over the sampled trajectories' spread there."""
    out = {}
    for a, name in enumerate(AXES):
        i = SI.P + a
        spread = float(trace.state[:, len(enc.t) - 1, i].max() - trace.state[:, len(enc.t) - 1, i].min())
        width = float(enc.hi[-1, i] - enc.lo[-1, i])
        out[name] = width / spread if spread > 0 else math.inf
    return out


def escapes(enc: Enclosure, trace: Trace) -> int:
    """Samples of the simulated trajectories outside the enclosure (zero tolerance)."""
    states = trace.state[:, : len(enc.t)]
    return int(((states < enc.lo[None]) | (states > enc.hi[None])).sum())
