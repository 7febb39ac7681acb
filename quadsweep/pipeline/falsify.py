"""Falsification: a search over one 20 s query (and the disturbance) for the episode that
brings a controller closest to violating the attitude spec, or furthest past it.

The search space is the unit cube, decoded into a query of the class's support
(:func:`quadsweep.env.queries.axis_breakpoints_from_unit`) and, under a condition, a disturbance of
its sampler's support:

| block | coordinates | decoded as |
|---|---|---|
| initial state | 10 | within the sampler's box (``initial_state_from_unit``) |
| query, per axis p, q, r | ``1 + 2 P`` each | first amplitude, then (duration, amplitude) per plateau |
| ``wind`` | ``3 + 6 G`` | the gusts (``gusts_from_unit``), peaks up to the severity |
| ``motor_failure`` | 1 | the loss of motor 1, in [0, severity] |

The initial state is searched too: over 20 s the altitude loop's response to it (a vehicle
that starts high, or tilted, sinks and saturates its thrust later) decides how much
authority is left when a plateau comes.

**Objective** (minimised): the clause margins of :func:`quadsweep.stl.observers.plateau_margins`, the
robustness (rad/s) of each clause's bound at every plateau start, minimised over the
plateaus and the axes, then over the clauses (``all``: the whole spec, a conjunction) or for
one clause. Negative is a violation, the event the OK columns count; its size says by how
much. Why these and not the implication's robustness, or margins relative to the step: see
:func:`~quadsweep.stl.observers.plateau_margins` (a flat floor at ``-d``; unbounded on tiny steps).

**Optimizers** (libraries, candidates judged in batches through the batch rollout):

| name | what | batch |
|---|---|---|
| ``random`` | uniform random search (PSY-TaLiRo's baseline) | 100 |
| ``cma`` | a random quarter, then CMA-ES (``cma``) from its worst (:class:`CmaSearch`) | 100, then 50 |

The worst case's reported figures come from judging it again alone (a batch of one), which
is what ``sweep evaluate --query-file`` does, so a replay reproduces them exactly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from quadsweep.env.conditions import Condition, check_condition
from quadsweep.env.controllers import Controller
from quadsweep.env.disturbances import (
    INITIAL_STATE_DIMS,
    GustSchedule,
    episode_signals,
    gust_unit_dims,
    gusts_from_unit,
    initial_state_from_unit,
)
from quadsweep.env.params import CONTROL_DT, SIM_DT, SUBSTEPS, check_failure_factor, get_preset
from quadsweep.env.queries import (
    QUERY_CLASSES,
    Breakpoints,
    QueryClass,
    axis_breakpoints_from_unit,
    get_query_class,
    n_control_steps,
    narrowed,
    on_control_grid,
    unit_dims,
)
from quadsweep.env.rollout import Disturbances, Trace, rollout
from quadsweep.errors import InputError, expect_int, expect_number
from quadsweep.pipeline.box import Box
from quadsweep.stl.observers import CLAUSES, plateau_margins, worst_plateau_start

OPTIMIZERS = ("cma", "random")
OBJECTIVES = ("all", *CLAUSES)
RANDOM_BATCH = 100
# rad/s: the smallest change between plateaus a search makes by default, the spec's d (see
# the module docstring: smaller changes let the spec judge steps it cannot be met on)
MIN_STEP = 0.05
CMA_SIGMA0 = 0.2  # of the unit cube, around the random phase's worst case
CMA_POPSIZE = 50  # per generation, one batch (the default, about 20 here, halves the batch speed)
CMA_RANDOM_SHARE = 0.25  # of the budget, before CMA-ES starts
WORST_CASE_VERSION = 1  # of the worst-case JSON file


@dataclass(frozen=True)
class SearchSpace:
    """What a falsification may choose: a query of ``query_class`` (narrowed by a search's
    own ranges) over ``horizon_s``, and the disturbance of ``condition`` up to ``severity``."""

    query_class: QueryClass
    condition: str = "nominal"
    severity: float = 0.0
    model: str = "paper"
    horizon_s: float = 20.0
    min_step: float = 0.0  # rad/s: the smallest change between plateaus

    @property
    def query_dims(self) -> int:
        return unit_dims(self.query_class, self.horizon_s)

    @property
    def disturbance_dims(self) -> int:
        if self.condition == "wind":
            return gust_unit_dims(get_preset(self.model).gust_sampler, self.horizon_s)
        return 1 if self.condition == "motor_failure" else 0

    @property
    def dims(self) -> int:
        return INITIAL_STATE_DIMS + 3 * self.query_dims + self.disturbance_dims


def search_space(
    query_class: str = "easy",
    condition: str = "nominal",
    severity: float | None = None,
    model: str = "paper",
    amplitude: tuple[float, float] | None = None,
    duration: tuple[float, float] | None = None,
    horizon_s: float = 20.0,
    min_step: float | None = None,
) -> SearchSpace:
    """The space of a search, its inputs checked (each error names its field). ``min_step``
    None: :data:`MIN_STEP`."""
    cls = narrowed(get_query_class(query_class), amplitude, duration)
    cond = Condition(check_condition(condition), severity)
    preset = get_preset(model)
    step = MIN_STEP if min_step is None else min_step
    if not 0 <= expect_number(step, "min_step", 0) <= cls.max_step:
        raise InputError(
            f"min_step: {step!r} is outside [0, {cls.max_step:g}] (the {cls.name} class's max step)"
        )
    return SearchSpace(cls, cond.name, cond.resolved(preset), model, horizon_s, float(step))


@dataclass(frozen=True)
class BoxSearch:
    """A search inside a box (:mod:`quadsweep.pipeline.box`): its coordinates' unit cube,
    the query its step. What a worst-case file records of its query: the widest class, the
    support a box's steps lie in (the box itself rides along)."""

    box: Box
    query_class: QueryClass = QUERY_CLASSES["hard"]
    min_step: float = 0.0

    @property
    def condition(self) -> str:
        return self.box.condition

    @property
    def severity(self) -> float:
        return self.box.loss[1]

    @property
    def model(self) -> str:
        return self.box.model

    @property
    def horizon_s(self) -> float:
        return self.box.horizon

    @property
    def dims(self) -> int:
        return len(self.box.coordinates())

    def candidate(self, u: np.ndarray) -> Candidate:
        x0, amplitude, factor = self.box.decode(u)
        return Candidate(x0, self.box.breakpoints(amplitude), check_failure_factor(factor), None)


class Candidate(NamedTuple):
    """One decoded point: an initial state, a query (breakpoints per axis), a disturbance."""

    initial_state: np.ndarray  # [10]
    breakpoints: tuple[Breakpoints, Breakpoints, Breakpoints]
    failure_factor: float
    gusts: GustSchedule | None


def decode(space: SearchSpace | BoxSearch, u: np.ndarray) -> Candidate:
    """The candidate at a point ``u`` [dims] of the unit cube."""
    if isinstance(space, BoxSearch):
        return space.candidate(u)
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    if u.shape != (space.dims,):
        raise InputError(f"candidate: expected {space.dims} coordinates, got shape {u.shape}")
    x0, u = initial_state_from_unit(u[:INITIAL_STATE_DIMS]), u[INITIAL_STATE_DIMS:]
    m = space.query_dims
    bps = tuple(
        axis_breakpoints_from_unit(u[a * m : (a + 1) * m], space.query_class, space.horizon_s, space.min_step)
        for a in range(3)
    )
    rest = u[3 * m :]
    factor, gusts = 1.0, None
    if space.condition == "motor_failure":
        factor = check_failure_factor(1.0 - space.severity * float(rest[0]))
    elif space.condition == "wind":
        gusts = gusts_from_unit(rest, get_preset(space.model).gust_sampler, space.horizon_s, space.severity)
    return Candidate(x0, bps, factor, gusts)  # type: ignore[arg-type]


def candidate_query(space: SearchSpace, cand: Candidate) -> np.ndarray:
    """The candidate's query on the control grid, [control steps, 3]."""
    return np.stack([on_control_grid(bp, space.horizon_s) for bp in cand.breakpoints], axis=-1)


def candidate_disturbances(space: SearchSpace, cands: list[Candidate]) -> Disturbances:
    """The batch rollout's disturbances for candidates (the wind as the sampler renders it)."""
    k = n_control_steps(space.horizon_s)
    n = len(cands)
    wind, feats = np.zeros((n, k * SUBSTEPS, 3)), np.zeros((n, k, 4))
    for i, c in enumerate(cands):
        if c.gusts is not None:
            episode_signals(
                c.gusts, SIM_DT * np.arange(k * SUBSTEPS), CONTROL_DT * np.arange(k), wind[i], feats[i]
            )
    x0 = np.stack([c.initial_state for c in cands])
    return Disturbances(x0, np.array([c.failure_factor for c in cands]), wind, feats)


class Judged(NamedTuple):
    margins: np.ndarray  # [B, 3 axes, 3 clauses] (quadsweep.stl.observers.CLAUSES order)
    trace: Trace


def judge(
    controller: Controller, space: SearchSpace, cands: list[Candidate], stl_preset: str = "published"
) -> Judged:
    """Roll out candidates in one batch and measure their clause margins."""
    queries = np.stack([candidate_query(space, c) for c in cands])
    dist = candidate_disturbances(space, cands)
    trace = rollout(
        controller, queries, space.condition, space.model, horizon=space.horizon_s, disturbances=dist
    )
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)
    return Judged(plateau_margins(trace.t, rates, trace.query, stl_preset), trace)


def worst_plateau_time(trace: Trace, axis: int, clause: int, stl_preset: str = "published") -> float:
    """When the plateau of episode 0's lowest ``clause`` margin on ``axis`` starts (s)."""
    rate = (trace.p, trace.q, trace.r)[axis][0]
    return worst_plateau_start(trace.t, rate, trace.query[0, :, axis], clause, stl_preset)


def objective_of(margins: np.ndarray, objective: str) -> np.ndarray:
    """[B] the minimised value: the smallest margin of one clause, or of all of them."""
    if objective not in OBJECTIVES:
        raise InputError(f"objective: unknown value {objective!r}; expected one of {', '.join(OBJECTIVES)}")
    picked = margins if objective == "all" else margins[..., CLAUSES.index(objective)]
    return picked.reshape(len(margins), -1).min(axis=1)


class Optimizer(Protocol):
    """An ask-and-tell search over the unit cube."""

    def ask(self, remaining: int) -> np.ndarray:
        """At most ``remaining`` points [B, dims] to judge next."""

    def tell(self, points: np.ndarray, values: np.ndarray) -> None:
        """Their objective values [B] (lower is worse for the controller)."""


class RandomSearch:
    """Uniform random points of the unit cube, 100 at a time."""

    def __init__(self, dims: int, seed: int):
        self.dims, self.rng = dims, np.random.default_rng(np.random.SeedSequence([int(seed), 0xF]))

    def ask(self, remaining: int) -> np.ndarray:
        return self.rng.random((min(RANDOM_BATCH, remaining), self.dims))

    def tell(self, points: np.ndarray, values: np.ndarray) -> None:
        pass


class CmaSearch:
    """CMA-ES (``cma``) in the unit cube, from the best point of a uniform random first phase.

    | phase | candidates | batch |
    |---|---|---|
    | random | the first :data:`CMA_RANDOM_SHARE` of the budget (the same points as ``random``'s) | 100 |
    | CMA-ES | the rest: mean at the random phase's worst case, sigma :data:`CMA_SIGMA0` | the population |

    Why not CMA-ES alone from a random mean: the objective is a minimum over some 90
    plateaus, a landscape of many narrow wells, and a random phase first finds one worth
    descending (global random search, then local refinement, as Breach's and S-TaLiRo's
    hybrid solvers do). Measured in ``bench/falsify.py``."""

    def __init__(self, dims: int, seed: int, popsize: int | None = None):
        self.seed, self.popsize = int(seed), popsize or CMA_POPSIZE
        self.random = RandomSearch(dims, seed)
        self.random_left: int | None = None
        self.best_value, self.best_point = math.inf, None
        self.es = None
        self._asked: list[np.ndarray] = []

    def ask(self, remaining: int) -> np.ndarray:
        if self.random_left is None:
            self.random_left = max(1, int(CMA_RANDOM_SHARE * remaining))
        if self.random_left > 0:
            points = self.random.ask(min(self.random_left, remaining))
            self.random_left -= len(points)
            return points
        if self.es is None:
            import cma

            opts = {"bounds": [0.0, 1.0], "seed": self.seed + 1, "verbose": -9, "tolfun": 0, "tolx": 0}
            self.es = cma.CMAEvolutionStrategy(self.best_point, CMA_SIGMA0, {**opts, "popsize": self.popsize})
        self._asked = self.es.ask()
        return np.clip(np.array(self._asked[:remaining]), 0.0, 1.0)

    def tell(self, points: np.ndarray, values: np.ndarray) -> None:
        i = int(np.argmin(values))
        if values[i] < self.best_value:
            self.best_value, self.best_point = float(values[i]), points[i].copy()
        if self.es is not None and len(points) == len(self._asked):  # a partial generation ends it
            self.es.tell(self._asked, [float(v) for v in values])


def make_optimizer(name: str, dims: int, seed: int, popsize: int | None = None) -> Optimizer:
    if name == "cma":
        return CmaSearch(dims, seed, popsize)
    if name == "random":
        return RandomSearch(dims, seed)
    raise InputError(f"optimizer: unknown value {name!r}; expected one of {', '.join(OPTIMIZERS)}")


class Falsification(NamedTuple):
    """A search's outcome. ``worst_*``: the worst candidate judged again alone."""

    worst: Candidate
    worst_point: np.ndarray  # [dims]
    worst_value: float  # the objective, replayed alone
    worst_margins: np.ndarray  # [3 axes, 3 clauses]
    worst_axis: int
    worst_clause: int
    search_value: float  # the objective as the batch measured it
    tried: int
    violating: int  # candidates with a negative objective
    best_so_far: np.ndarray  # [tried]: the running minimum, for convergence plots
    trace: Trace  # the worst case's (one episode)
    search_s: float


def falsify(
    controller: Controller,
    space: SearchSpace,
    budget: int = 2000,
    optimizer: str = "cma",
    seed: int = 0,
    objective: str = "all",
    stl_preset: str = "published",
    popsize: int | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> Falsification:
    """Search ``budget`` candidates for the lowest objective; deterministic for a seed."""
    expect_int(budget, "budget", 1, "a positive number of candidates")
    objective_of(np.zeros((1, 3, 3)), objective)  # checks the name
    opt = make_optimizer(optimizer, space.dims, seed, popsize)
    t0 = time.perf_counter()
    best_u, best_v, values = None, math.inf, []
    while len(values) < budget:
        points = opt.ask(budget - len(values))
        cands = [decode(space, u) for u in points]
        v = objective_of(judge(controller, space, cands, stl_preset).margins, objective)
        opt.tell(points, v)
        i = int(np.argmin(v))
        if v[i] < best_v:
            best_u, best_v = points[i].copy(), float(v[i])
        values.extend(v.tolist())
        if progress:
            progress(len(values), best_v)
    search_s = time.perf_counter() - t0
    worst = decode(space, best_u)
    again = judge(controller, space, [worst], stl_preset)
    margins = again.margins[0]
    picked = margins if objective == "all" else margins[:, [CLAUSES.index(objective)]]
    axis, clause = np.unravel_index(int(np.argmin(picked)), picked.shape)
    clause = int(clause) if objective == "all" else CLAUSES.index(objective)
    values_arr = np.array(values)
    return Falsification(
        worst=worst,
        worst_point=best_u,
        worst_value=float(objective_of(again.margins, objective)[0]),
        worst_margins=margins,
        worst_axis=int(axis),
        worst_clause=clause,
        search_value=best_v,
        tried=len(values),
        violating=int((values_arr < 0).sum()),
        best_so_far=np.minimum.accumulate(values_arr),
        trace=again.trace,
        search_s=search_s,
    )
