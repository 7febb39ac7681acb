"""How far a float32 evaluation of an MLP can be from its exact value: a per-input bound,
the dot products' gamma_n bound carried through the layers (Higham, *Accuracy and Stability
of Numerical Algorithms*, sec. 3.1). The exported C is held to it (tests/test_firmware.py),
so a figure of how close the C is to the policy comes with the bound it must stay within.
"""

from __future__ import annotations

import numpy as np

from quadsweep.pipeline.checkpoint import MlpActor

U = 2.0**-24  # float32's unit roundoff


def gamma(n: int) -> float:
    return n * U / (1 - n * U)


def float64_with_bound(actor: MlpActor, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The network in float64 on the same float32 weights and inputs, and per input and output
    a bound on how far a float32 evaluation (any summation order, fused or not) can be from it: each
    layer's dot products add gamma_(n+1) (sum |x w| + |b|) to the error carried through |W|;
    ReLU carries it as it is; tanh scales it by its largest slope within the error's reach and
    adds its own few ulps."""
    x = obs.astype(np.float64)
    err = np.zeros_like(x)
    last = len(actor.weights) - 1
    for k, (w32, b32) in enumerate(zip(actor.weights, actor.biases, strict=True)):
        w, b = w32.astype(np.float64), b32.astype(np.float64)
        n = w.shape[0]
        y = x @ w + b
        err = err @ np.abs(w) + gamma(n + 1) * ((np.abs(x) + err) @ np.abs(w) + np.abs(b))
        err += np.abs(y) * U  # the result's own rounding to float32
        if k < last or actor.output == "tanh":
            if k < last and actor.activation == "relu":
                y = np.maximum(y, 0.0)
            else:  # the slope of tanh over [|y| - err, |y| + err] at most that at its low end
                slope = 1.0 - np.tanh(np.maximum(np.abs(y) - err, 0.0)) ** 2
                y = np.tanh(y)
                err = err * slope + 4 * U * np.abs(y) + 1e-30  # tanhf: within a few ulps (glibc's, newlib's)
        x = y
    return x, err
