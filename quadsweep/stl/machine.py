"""The numba kernel of the fast evaluator: a register machine that runs a compiled STL
program on each trace, row by row.

A program is a table of instructions ``(op, dst, a1, a2, a3, window)`` with float
arguments ``(c1, c2)``; registers are rows of length n + 1 (column 0: the virtual sample
before the trace). Booleans are 0.0/1.0. Every instruction is O(n) per trace: window
extremes by van Herk-Gil-Werman (uniform time base) or a monotone deque (any time base),
untils by a backward scan for the next sample where the condition holds.

Operands of each opcode (``R[x]``: register x; ``win``: index into the window tables; a
flag "max" is 1.0 for max/exists, 0.0 for min/forall; unused fields are 0):

| op | dst | a1 | a2 | a3 | win | c1 | c2 |
|---|---|---|---|---|---|---|---|
| CONST | value | | | | | the constant | |
| SIGNAL | value | signal index | | | | | |
| TIME | t | | | | | | |
| ADD ... GE, AND, OR | value | left | right | | | | |
| NEG, ABS, NOT | value | operand | | | | | |
| ITE | value | condition | then | else | | | |
| MARGIN | robustness | left | right | | | scale | |
| WINDOW | extreme over [t+a, t+b] | source | | | (a, b) | | max |
| FIRST | first index in [t+a, t+b] where R[a1] holds | condition | 2nd destination: found | | (a, b) | | |
| TAKE | R[a1] at that index, else c1 | source | index | found | | default | |
| SPAN | extreme of R[a1] from t to that index, else c1 | source | index | found | | default | max |
| AVG_WEIGHT | robust Uavg weight times R[a1] | worst | index | found | | a | b |
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

(
    CONST,
    SIGNAL,
    TIME,
    ADD,
    SUB,
    MUL,
    DIV,
    NEG,
    ABS,
    MIN,
    MAX,
    LT,
    LE,
    GT,
    GE,
    NOT,
    AND,
    OR,
    ITE,
    MARGIN,
    WINDOW,
    FIRST,
    TAKE,
    SPAN,
    AVG_WEIGHT,
) = range(25)


@njit(cache=True, inline="always")
def vhgw_padded_length(n, w):
    """Length of the padded copy y of an n-sample register for windows of w samples: whole
    blocks of w covering every window start plus one more block for the last window's end."""
    return ((n - 1 + w) // w + 1) * w


@njit(cache=True, inline="always")
def _wins(v, w, is_max):
    """Whether v replaces w as the window extreme (nan wins over everything)."""
    return math.isnan(v) or (not math.isnan(w) and (v >= w if is_max else v <= w))


@njit(cache=True, inline="always")
def _nan_extreme(a, b, is_max):
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return max(a, b) if is_max else min(a, b)


@njit(cache=True)
def _deque_extreme(x, lo, hi, is_max, out, dq):
    """out[i] = extreme of x[lo[i] .. hi[i]] for non-decreasing lo <= hi."""
    n = x.shape[0]
    head, tail, nxt = 0, 0, 0
    for i in range(n):
        while nxt <= hi[i]:
            v = x[nxt]
            while tail > head and _wins(v, x[dq[tail - 1]], is_max):
                tail -= 1
            dq[tail] = nxt
            tail += 1
            nxt += 1
        while dq[head] < lo[i]:
            head += 1
        out[i] = x[dq[head]]


@njit(cache=True)
def _vhgw_extreme(x, lo_off, hi_off, is_max, out, y, prefix, suffix):
    """out[i] = extreme of x[clip(i+lo_off) .. clip(i+hi_off)] for i >= 1 (clipped to
    [0, n-1]); out[0] = x[0]. Prefix/suffix extremes over blocks of the window width."""
    n = x.shape[0]
    w = hi_off - lo_off + 1
    base = 1 + lo_off  # y[p] = x[p + base]: sample i's window is y[i-1 .. i-1+w-1]
    m = vhgw_padded_length(n, w)
    for p in range(m):
        y[p] = x[min(max(p + base, 0), n - 1)]
    for start in range(0, m, w):
        acc = y[start]
        for p in range(start, start + w):
            if _wins(y[p], acc, is_max):
                acc = y[p]
            prefix[p] = acc
        acc = y[start + w - 1]
        for p in range(start + w - 1, start - 1, -1):
            if _wins(y[p], acc, is_max):
                acc = y[p]
            suffix[p] = acc
    out[0] = x[0]
    for i in range(1, n):
        a, b = suffix[i - 1], prefix[i - 1 + w - 1]
        out[i] = a if _wins(a, b, is_max) else b


@njit(cache=True, error_model="numpy")
def _pointwise(op, r, x, z, v, c1):
    """A pointwise instruction; one tight loop per op so that each vectorises."""
    n = r.shape[0]
    if op == ADD:
        for i in range(n):
            r[i] = x[i] + z[i]
    elif op == SUB:
        for i in range(n):
            r[i] = x[i] - z[i]
    elif op == MUL:
        for i in range(n):
            r[i] = x[i] * z[i]
    elif op == DIV:
        for i in range(n):
            r[i] = x[i] / z[i]  # IEEE: x/0 = +-inf, 0/0 = nan
    elif op == NEG:
        for i in range(n):
            r[i] = -x[i]
    elif op == ABS:
        for i in range(n):
            r[i] = abs(x[i])
    elif op == MIN:
        for i in range(n):
            r[i] = _nan_extreme(x[i], z[i], False)
    elif op == MAX:
        for i in range(n):
            r[i] = _nan_extreme(x[i], z[i], True)
    elif op == LT:
        for i in range(n):
            r[i] = 1.0 if x[i] < z[i] else 0.0
    elif op == LE:
        for i in range(n):
            r[i] = 1.0 if x[i] <= z[i] else 0.0
    elif op == GT:
        for i in range(n):
            r[i] = 1.0 if x[i] > z[i] else 0.0
    elif op == GE:
        for i in range(n):
            r[i] = 1.0 if x[i] >= z[i] else 0.0
    elif op == NOT:
        for i in range(n):
            r[i] = 1.0 - x[i]
    elif op == AND:
        for i in range(n):
            r[i] = min(x[i], z[i])
    elif op == OR:
        for i in range(n):
            r[i] = max(x[i], z[i])
    elif op == ITE:
        for i in range(n):
            r[i] = z[i] if x[i] != 0.0 else v[i]
    elif op == MARGIN:
        for i in range(n):
            r[i] = 0.0 if x[i] == z[i] else c1 * (x[i] - z[i])


@njit(cache=True, error_model="numpy")
def _run_trace(
    k,
    prog,
    cargs,
    signals,
    defaults,
    ext_t,
    uniform,
    offsets,
    lo_tab,
    hi_tab,
    n_regs,
    vhgw_len,
    out_regs,
    out,
):
    n = ext_t.shape[0]
    R = np.empty((n_regs, n))
    dq = np.empty(n, dtype=np.int64)
    # Integer scratch rows, reused by instruction: FIRST keeps its "next true sample" in lo;
    # SPAN its window bounds in lo and hi.
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    y = np.empty(vhgw_len)
    prefix = np.empty(vhgw_len)
    suffix = np.empty(vhgw_len)
    for ins in range(prog.shape[0]):
        op, d, a1, a2, a3, win = prog[ins]
        c1, c2 = cargs[ins, 0], cargs[ins, 1]
        r = R[d]
        if op == CONST:
            for i in range(n):
                r[i] = c1
        elif op == SIGNAL:
            r[0] = defaults[a1]
            src = signals[a1, k]
            for i in range(1, n):
                r[i] = src[i - 1]
        elif op == TIME:
            for i in range(n):
                r[i] = ext_t[i]
        elif op == WINDOW:
            if uniform:
                _vhgw_extreme(R[a1], offsets[win, 0], offsets[win, 1], c2 == 1.0, r, y, prefix, suffix)
            else:
                _deque_extreme(R[a1], lo_tab[win], hi_tab[win], c2 == 1.0, r, dq)
        elif op == FIRST:
            # r: index of the first real sample of [max(L,1), R] where R[a1] holds (clipped
            # to n-1 when there is none); R[a2]: 1.0 if found. Backward scan for "next true".
            nxt = n
            found = R[a2]
            for i in range(n - 1, -1, -1):
                if R[a1][i] != 0.0:
                    nxt = i
                lo[i] = nxt
            L, H = lo_tab[win], hi_tab[win]
            for i in range(n):
                j = lo[max(L[i], 1)]  # non-decreasing in i, as SPAN's deque needs
                found[i] = 1.0 if (i > 0 and j <= H[i]) else 0.0
                r[i] = min(j, n - 1)
        elif op == TAKE:
            src, idx, fnd = R[a1], R[a2], R[a3]
            for i in range(n):
                r[i] = src[int(idx[i])] if fnd[i] != 0.0 else c1
        elif op == SPAN:
            idx, fnd = R[a2], R[a3]
            for i in range(n):
                j = int(idx[i])
                lo[i] = min(i, j)
                hi[i] = max(i, j)
            _deque_extreme(R[a1], lo, hi, c2 == 1.0, r, dq)
            for i in range(n):
                if fnd[i] == 0.0:
                    r[i] = c1
        elif op == AVG_WEIGHT:
            # robust Uavg: (t + b - max(t', t + a)) * worst, 0 * inf = 0; -inf if not found
            worst, idx, fnd = R[a1], R[a2], R[a3]
            for i in range(n):
                if fnd[i] == 0.0:
                    r[i] = -math.inf
                else:
                    t = ext_t[i]
                    weight = max(0.0, (t + c2) - max(ext_t[int(idx[i])], t + c1))
                    r[i] = 0.0 if weight == 0.0 else weight * worst[i]
        else:
            _pointwise(op, r, R[a1], R[a2], R[a3], c1)
    for e in range(out_regs.shape[0]):
        src = R[out_regs[e]]
        dst = out[e, k]
        for i in range(1, n):
            dst[i - 1] = src[i]


@njit(cache=True, parallel=True)
def run_program(
    prog, cargs, signals, defaults, ext_t, uniform, offsets, lo_tab, hi_tab, n_regs, vhgw_len, out_regs, out
):
    """Run a program on every trace: out[export, trace, sample]."""
    for k in prange(signals.shape[1]):
        _run_trace(
            k,
            prog,
            cargs,
            signals,
            defaults,
            ext_t,
            uniform,
            offsets,
            lo_tab,
            hi_tab,
            n_regs,
            vhgw_len,
            out_regs,
            out,
        )
