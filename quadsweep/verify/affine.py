"""Affine forms with sound rounding: the set representation of ``sweep verify``.

A quantity is ``c + sum_i g_i eps_i + e eta`` with every ``eps_i`` in [-1, 1] shared by all
quantities (the box's coordinates, and a symbol for each rounding of a PWM, each relaxed
ReLU and each join of two branches), and ``eta`` in [-1, 1] its own (the error no symbol
tracks). Linear operations keep the correlations between quantities, which is what keeps
a closed loop's enclosure from growing at every step as intervals do (the wrapping effect);
the nonlinear ones add a bounded remainder to ``e`` (affine arithmetic, as in Stolfi and de
Figueiredo, and the zonotopes of RINO and DeepZ).

What the enclosure holds: the value that the simulator's own floating-point computation of
the same expression gives, for every point of the box. Each operation mirrors one of the
simulator's (the same operands in the same order), and adds to ``e``:

| source | bound added |
|---|---|
| the simulator rounding its result (float64) | ``u |result|``, u = 2^-53 |
| our own rounding of ``c`` and every ``g_i`` | ``u (|c| + sum |g_i|)`` |
| a float32 dot product of n terms (the network) | ``gamma_(n+1) (sum |w| |x| + |b|)``, u = 2^-24 |
| libm's sin, cos, numpy's tanh | 2 ulp of the result (8 in float32) |

Every bound is itself computed in float64 and inflated by ``1 + 2^-50``, so that its own
rounding cannot make it too small; the ranges that the remainders of sin, cos, tanh and 1/x
need are computed here and widened outward by a few ulps (libm's error is below one). A
test holds each operation against its concrete counterpart on degenerate inputs and
against python-flint's arb balls.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

U64 = 2.0**-53  # unit roundoff of float64
U32 = 2.0**-24  # of float32
INFLATE = 1.0 + 2.0**-50  # on every bound computed in float64
TINY = 2.0**-1000  # an absolute floor, against underflow
LIBM = 4 * U64  # sin, cos: 2 ulp
TANH32 = 8 * U32  # numpy's float32 tanh: 8 ulp of the result


class EnclosureLost(ArithmeticError):
    """The enclosure grew past what the model can be evaluated on (a division by a range
    holding 0, more symbols than its capacity): no bound holds for the box, which is not
    a bug; a smaller box may be enclosed."""


class Symbols:
    """The shared noise symbols of one enclosure: a fixed capacity, handed out in order."""

    def __init__(self, capacity: int = 512):
        self.capacity = capacity
        self.count = 0

    def fresh(self) -> int:
        if self.count >= self.capacity:
            raise EnclosureLost(f"the enclosure needs more than {self.capacity} noise symbols")
        self.count += 1
        return self.count - 1

    def zeros(self) -> np.ndarray:
        return np.zeros(self.capacity)


class Interval(NamedTuple):
    lo: float
    hi: float

    @property
    def width(self) -> float:
        return self.hi - self.lo

    def contains(self, x: float) -> bool:
        return self.lo <= x <= self.hi


def _up(x: float) -> float:
    """A float64 bound computed with rounding, made safe: inflated, and at least TINY."""
    return x * INFLATE + TINY


class Affine:
    """``c + g . eps + e eta`` over the symbols of ``sym``."""

    __slots__ = ("sym", "c", "g", "e")

    def __init__(self, sym: Symbols, c: float, g: np.ndarray | None = None, e: float = 0.0):
        self.sym, self.c, self.e = sym, float(c), float(e)
        self.g = sym.zeros() if g is None else g

    # --- construction ---
    @classmethod
    def constant(cls, sym: Symbols, value: float) -> Affine:
        return cls(sym, value)

    @classmethod
    def of_interval(cls, sym: Symbols, lo: float, hi: float) -> Affine:
        """A box coordinate: [lo, hi] as ``mid + rad eps_new`` (exact where the float mid and
        radius are; the rest in ``e``)."""
        if lo == hi:
            return cls(sym, lo)
        mid, rad = 0.5 * lo + 0.5 * hi, 0.5 * hi - 0.5 * lo
        g = sym.zeros()
        g[sym.fresh()] = rad
        # mid +- rad in floats may miss an end by an ulp: cover both ends
        slack = max(abs((mid - rad) - lo), abs((mid + rad) - hi))
        return cls(sym, mid, g, _up(slack + U64 * (abs(mid) + rad)))

    def copy(self) -> Affine:
        return Affine(self.sym, self.c, self.g.copy(), self.e)

    def condensed(self) -> Affine:
        """The same set, its own error ``e`` made a new shared symbol: what a loop's state
        must carry from step to step, since an error fed back through the loop keeps its
        sign there, and an ``e`` of its own would be counted again at every step with
        either sign (the wrapping effect)."""
        if self.e == 0.0:
            return self.copy()
        g = self.g.copy()
        g[self.sym.fresh()] = self.e
        return Affine(self.sym, self.c, g, 0.0)

    # --- bounds ---
    def radius(self) -> float:
        return _up(float(np.abs(self.g).sum()) + self.e)

    def magnitude(self) -> float:
        return _up(abs(self.c) + float(np.abs(self.g).sum()) + self.e)

    def interval(self) -> Interval:
        r = self.radius()
        return Interval(float(np.nextafter(self.c - r, -np.inf)), float(np.nextafter(self.c + r, np.inf)))

    # --- the result of an operation, with both roundings added ---
    def _rounded(
        self, c: float, g: np.ndarray, e: float, ours: float | None = None, sim: float = U64
    ) -> Affine:
        """``ours``: a bound on our own rounding of c and g (default: one rounding of each);
        ``sim``: the simulator's rounding of its result, relative to the result's magnitude."""
        coef = abs(c) + float(np.abs(g).sum())
        if ours is None:
            ours = U64 * coef
        return Affine(self.sym, c, g, _up(e + ours + sim * (coef + e)))

    # --- linear operations ---
    def __add__(self, other: Affine | float) -> Affine:
        if isinstance(other, Affine):
            return self._rounded(self.c + other.c, self.g + other.g, self.e + other.e)
        return self._rounded(self.c + other, self.g.copy(), self.e)

    __radd__ = __add__

    def __neg__(self) -> Affine:
        return Affine(self.sym, -self.c, -self.g, self.e)  # exact

    def __sub__(self, other: Affine | float) -> Affine:
        if isinstance(other, Affine):
            return self._rounded(self.c - other.c, self.g - other.g, self.e + other.e)
        return self._rounded(self.c - other, self.g.copy(), self.e)

    def __rsub__(self, other: float) -> Affine:
        return self._rounded(other - self.c, -self.g, self.e)

    def __mul__(self, other: Affine | float) -> Affine:
        if isinstance(other, Affine):
            return multiply(self, other)
        k = float(other)
        return self._rounded(k * self.c, k * self.g, abs(k) * self.e)

    __rmul__ = __mul__

    def __truediv__(self, other: Affine | float) -> Affine:
        if isinstance(other, Affine):
            return multiply(self, reciprocal(other), ops=2)
        k = float(other)
        return self._rounded(self.c / k, self.g / k, self.e / abs(k))

    def __rtruediv__(self, other: float) -> Affine:
        return reciprocal(self) * float(other)


def multiply(a: Affine, b: Affine, ops: int = 1) -> Affine:
    """``a * b``: the linear part, and the product of the two deviations in ``e``; ``ops``:
    how many of the simulator's operations it stands for."""
    ga, gb = float(np.abs(a.g).sum()), float(np.abs(b.g).sum())
    ra, rb = ga + a.e, gb + b.e
    c = a.c * b.c
    g = a.c * b.g + b.c * a.g
    e = abs(a.c) * b.e + abs(b.c) * a.e + ra * rb
    ours = U64 * abs(c) + 2 * U64 * (abs(a.c) * gb + abs(b.c) * ga)
    return a._rounded(c, g, e, ours, U64 * ops)


def square(a: Affine) -> Affine:
    """``a * a`` (the simulator's ``x ** 2``): the deviation's square is in [0, r^2]."""
    r = float(np.abs(a.g).sum()) + a.e
    c = a.c * a.c + 0.5 * r * r
    g = 2.0 * a.c * a.g
    e = 2.0 * abs(a.c) * a.e + 0.5 * r * r
    ours = 2 * U64 * (abs(c) + float(np.abs(g).sum()))
    return a._rounded(c, g, e, ours)


# --- smooth functions: ranges rounded outward, then the mean-value form ---
#
# codac's intervals would give these ranges, but every codac operation leaves the FPU
# rounding upward (IBEX's arithmetic sets the mode and keeps it): in a process that also
# simulates, every later float operation, numpy's and numba's included, would round up.
# A test holds the process's rounding mode at round-to-nearest after an enclosure.


def _out(lo: float, hi: float, ulps: int = 4) -> Interval:
    """[lo, hi] widened by ``ulps`` ulps on each side (libm's sin, cos, tanh: <= 1 ulp)."""
    for _ in range(ulps):
        lo, hi = float(np.nextafter(lo, -np.inf)), float(np.nextafter(hi, np.inf))
    return Interval(lo, hi)


def _crosses(lo: float, hi: float, phase: float) -> bool:
    """Whether [lo, hi] holds a point ``phase + 2 pi k``."""
    k = math.ceil((lo - phase) / (2 * math.pi) - 1e-12)
    return phase + 2 * math.pi * k <= hi + 1e-12


def sin_range(lo: float, hi: float) -> Interval:
    if hi - lo >= 2 * math.pi:
        return Interval(-1.0, 1.0)
    vals = [math.sin(lo), math.sin(hi)]
    top = 1.0 if _crosses(lo, hi, math.pi / 2) else max(vals)
    bottom = -1.0 if _crosses(lo, hi, -math.pi / 2) else min(vals)
    box = _out(bottom, top)
    return Interval(max(box.lo, -1.0), min(box.hi, 1.0))


def cos_range(lo: float, hi: float) -> Interval:
    if hi - lo >= 2 * math.pi:
        return Interval(-1.0, 1.0)
    vals = [math.cos(lo), math.cos(hi)]
    top = 1.0 if _crosses(lo, hi, 0.0) else max(vals)
    bottom = -1.0 if _crosses(lo, hi, math.pi) else min(vals)
    box = _out(bottom, top)
    return Interval(max(box.lo, -1.0), min(box.hi, 1.0))


def tanh_range(lo: float, hi: float) -> Interval:
    return _out(math.tanh(lo), math.tanh(hi))  # increasing


def tanh_slope_range(lo: float, hi: float) -> Interval:
    """1 - tanh^2: even, decreasing in |x|. Near |x| large the subtraction cancels, so the
    widening is absolute: tanh's ulp near 1 and the square's rounding, well under 1e-15."""
    near = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
    far = max(abs(lo), abs(hi))
    low = 1.0 - math.tanh(far) ** 2 - 1e-15
    high = 1.0 - math.tanh(near) ** 2 + 1e-15
    return Interval(max(low, 0.0), min(high, 1.0))


def inverse_range(lo: float, hi: float) -> Interval:
    """1/x on [lo, hi], 0 outside it (decreasing)."""
    return _out(1.0 / hi, 1.0 / lo)


def inverse_slope_range(lo: float, hi: float) -> Interval:
    """-1/x^2 on [lo, hi], 0 outside it: increasing for x > 0, decreasing for x < 0."""
    a, b = -1.0 / (lo * lo), -1.0 / (hi * hi)
    return _out(min(a, b), max(a, b), 8)


def mean_value(a: Affine, value_range, slope_range, libm: float) -> Affine:
    """``f(a)`` for a smooth ``f``, given enclosures of f and f' over an interval, by the
    mean-value form around the centre: f(c) (its enclosure's middle, the rest in ``e``),
    the slope f'(c) on every deviation, and the remainder ``max |f'(range) - f'(c)| r``.
    ``libm``: the simulator's error in evaluating f, relative to its result."""
    fc = value_range(a.c, a.c)
    sc = slope_range(a.c, a.c)
    s = 0.5 * sc.lo + 0.5 * sc.hi
    box = a.interval()
    dev = slope_range(box.lo, box.hi)
    worst = _up(max(abs(dev.lo - s), abs(dev.hi - s)))
    r = float(np.abs(a.g).sum()) + a.e
    c = 0.5 * fc.lo + 0.5 * fc.hi
    e = _up(0.5 * (fc.hi - fc.lo) + U64 * abs(c)) + abs(s) * a.e + worst * r
    return a._rounded(c, s * a.g, e, U64 * abs(s) * float(np.abs(a.g).sum()), U64 + libm)


def sin(a: Affine) -> Affine:
    return mean_value(a, sin_range, cos_range, LIBM)


def cos(a: Affine) -> Affine:
    return mean_value(a, cos_range, _minus_sin_range, LIBM)


def _minus_sin_range(lo: float, hi: float) -> Interval:
    box = sin_range(lo, hi)
    return Interval(-box.hi, -box.lo)


def reciprocal(a: Affine) -> Affine:
    """``1 / a``; its range must not hold 0."""
    box = a.interval()
    if box.lo <= 0.0 <= box.hi:
        raise EnclosureLost(f"a division by a quantity in [{box.lo:g}, {box.hi:g}], which holds 0")
    return mean_value(a, inverse_range, inverse_slope_range, 0.0)


def tanh32(a: Affine) -> Affine:
    """numpy's float32 ``tanh``."""
    return mean_value(a, tanh_range, tanh_slope_range, TANH32)


# --- non-smooth operations, each enclosed ---


def relu(a: Affine, exact: bool = True) -> Affine:
    """``max(a, 0)``: itself or 0 where the range decides; else DeepZ's parallelogram
    ``lam a + t/2 +- t/2`` with ``lam = hi / (hi - lo)`` (any lam in [0, 1] is sound with its
    own t, the largest ``relu(x) - lam x`` on the range). ``exact``: the simulator computes
    this without rounding (numpy's maximum), so nothing is added for it."""
    box = a.interval()
    if box.lo >= 0.0:
        return a.copy()
    if box.hi <= 0.0:
        return Affine(a.sym, 0.0)
    lam = min(1.0, max(0.0, box.hi / (box.hi - box.lo)))
    t = _up(max(-lam * box.lo, box.hi - lam * box.hi))
    g = lam * a.g
    idx = a.sym.fresh()
    g[idx] += 0.5 * t
    c = lam * a.c + 0.5 * t
    ours = 2 * U64 * (abs(c) + float(np.abs(g).sum()))
    return a._rounded(c, g, lam * a.e, ours, 0.0 if exact else U64)


def maximum(a: Affine, floor: float) -> Affine:
    """``max(a, floor)`` (the simulator's ``max`` and numpy's ``clip`` from below)."""
    return relu(a - floor) + floor


def minimum(a: Affine, ceiling: Affine | float) -> Affine:
    """``min(a, ceiling)``: ``a - relu(a - ceiling)``."""
    box_a = a.interval()
    box_c = ceiling.interval() if isinstance(ceiling, Affine) else Interval(ceiling, ceiling)
    if box_a.hi <= box_c.lo:
        return a.copy()
    if box_a.lo >= box_c.hi:
        return ceiling.copy() if isinstance(ceiling, Affine) else Affine(a.sym, ceiling)
    return a - relu(a - ceiling)


def clip(a: Affine, lo: float, hi: float) -> Affine:
    """``min(max(a, lo), hi)``: itself wherever the range lies within."""
    box = a.interval()
    if lo <= box.lo and box.hi <= hi:
        return a.copy()
    return minimum(maximum(a, lo), hi)


def rint(a: Affine) -> Affine:
    """``np.rint``: a constant where every value of the range rounds alike; else ``a + 1/2
    eps_new`` (rint(x) - x lies in [-1/2, 1/2])."""
    box = a.interval()
    lo, hi = np.rint(box.lo), np.rint(box.hi)
    if lo == hi:
        return Affine(a.sym, float(lo))
    g = a.g.copy()
    g[a.sym.fresh()] = 0.5
    return Affine(a.sym, a.c, g, a.e)  # exact: the deviation is the symbol's


def join(a: Affine, b: Affine) -> Affine:
    """Either ``a`` or ``b`` (a branch the box does not decide): their mean, plus a new
    symbol as large as half their difference."""
    mid = (a + b) * 0.5
    half = (a - b).magnitude() * 0.5
    g = mid.g.copy()
    g[a.sym.fresh()] = _up(half)
    return Affine(a.sym, mid.c, g, mid.e)


def to_float32(a: Affine) -> Affine:
    """The cast of a float64 value to float32 (round to nearest)."""
    return Affine(a.sym, a.c, a.g.copy(), _up(a.e + U32 * a.magnitude()))


def dense32(inputs: list[Affine], weights: np.ndarray, bias: np.ndarray) -> list[Affine]:
    """A float32 dense layer ``x @ W + b`` (numpy's sgemm: any order of summation, fused or
    not): the exact affine map, and each output's ``gamma_(n+1) (sum |w| |x| + |b|)``."""
    n = len(inputs)
    gamma = (n + 1) * U32 / (1.0 - (n + 1) * U32)
    C = np.array([x.c for x in inputs])
    G = np.stack([x.g for x in inputs])  # [n, symbols]
    E = np.array([x.e for x in inputs])
    M = np.array([x.magnitude() for x in inputs])
    W = weights.astype(np.float64)
    b = bias.astype(np.float64)
    A = np.abs(G).sum(axis=1)
    out = []
    for j in range(W.shape[1]):
        w = W[:, j]
        c = float(C @ w + b[j])
        g = w @ G
        e = float(np.abs(w) @ E)
        float32 = gamma * (float(np.abs(w) @ M) + abs(b[j]))  # the simulator's
        ours = (n + 2) * U64 * (float(np.abs(w) @ (np.abs(C) + A)) + abs(b[j]))
        out.append(inputs[0]._rounded(c, g, e + float32, ours, 0.0))
    return out
