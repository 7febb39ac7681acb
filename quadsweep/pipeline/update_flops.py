"""The floating-point work of one gradient step of an off-policy algorithm: the matrix
multiplies of its networks' dense layers, as its SBX update computes them.

A dense layer of ``n`` inputs and ``m`` outputs on a batch of ``B`` rows costs ``2 B n m``
floating-point operations (a multiply and an add per weight and row) for each of three
products: the forward pass ``X W``, the gradient of its input ``dY W^T``, the gradient of
its weights ``X^T dY``. What a network goes through in an update is one of three passes:

| pass | products | where |
|---|---|---|
| ``FORWARD`` | ``X W`` | targets: the next action, the target critics |
| ``INPUT_GRAD`` | ``X W``, ``dY W^T`` | the critics in the actor's loss (to the action) |
| ``FULL`` | ``X W``, ``X^T dY``; ``dY W^T`` past the first layer | a network trained on data |

Per gradient step, as SBX 0.28 writes each update (``sbx/<algo>/<algo>.py``):

| algo | critic step | actor step, every ``policy_delay`` |
|---|---|---|
| td3, ddpg | target actor and critics FORWARD; critics FULL | actor FULL; critics INPUT_GRAD |
| sac, droq | actor FORWARD; target critics FORWARD; critics FULL | the same |
| tqc | the same, critics of ``n_quantiles`` outputs | the same |
| crossq | actor FORWARD; critics FULL on 2B rows (current, next) | the same |

All ``n_critics`` critics take part each time (SBX computes them as one vectorised network
and takes their minimum or mean). The Gaussian actors (SAC, TQC, DroQ, CrossQ) end in two
heads, the mean and the log-std, counted as one layer of ``2 a`` outputs. Not counted: the
elementwise work (activations, normalisation, dropout, Adam, the soft target update,
TQC's pairwise quantile loss), which is linear in the parameters or the batch; so this is
the work a matrix-multiply roofline bounds (``bench/update_cost.py``).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple


class Pass(IntEnum):
    FORWARD = 1
    INPUT_GRAD = 2
    FULL = 3


class Shapes(NamedTuple):
    """The networks of an update: observation and action sizes, hidden widths, batch."""

    obs_dim: int
    act_dim: int
    actor_layers: tuple[int, ...]
    critic_layers: tuple[int, ...]
    batch: int
    n_critics: int = 2
    critic_outputs: int = 1  # TQC: its quantiles per critic
    gaussian_actor: bool = True  # a mean and a log-std head


class Product(NamedTuple):
    """One matrix product of an update: ``[rows, inner] @ [inner, cols]``, ``count`` times
    in the critic step or the actor step."""

    rows: int
    inner: int
    cols: int
    count: int
    step: str  # "critic" or "actor"

    @property
    def flops(self) -> int:
        return 2 * self.rows * self.inner * self.cols * self.count


def pass_products(sizes: tuple[int, ...], rows: int, kind: Pass, count: int, step: str) -> list[Product]:
    """The products of ``count`` passes of ``rows`` rows through the dense layers
    ``sizes[0] -> sizes[1] -> ...``."""
    out = []
    for i, (n, m) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        out.append(Product(rows, n, m, count, step))  # X W
        # the input of a network trained on data is not differentiated (its first layer)
        if kind is Pass.INPUT_GRAD or (kind is Pass.FULL and i > 0):
            out.append(Product(rows, m, n, count, step))  # dY W^T
        if kind is Pass.FULL:
            out.append(Product(n, rows, m, count, step))  # X^T dY
    return out


def actor_sizes(s: Shapes) -> tuple[int, ...]:
    head = 2 * s.act_dim if s.gaussian_actor else s.act_dim
    return (s.obs_dim, *s.actor_layers, head)


def critic_sizes(s: Shapes) -> tuple[int, ...]:
    return (s.obs_dim + s.act_dim, *s.critic_layers, s.critic_outputs)


def products(algo: str, s: Shapes) -> list[Product]:
    """Every matrix product of ``algo``'s critic step and actor step (see the table)."""
    actor, critic, b, k = actor_sizes(s), critic_sizes(s), s.batch, s.n_critics
    out = pass_products(actor, b, Pass.FULL, 1, "actor")
    out += pass_products(critic, b, Pass.INPUT_GRAD, k, "actor")
    out += pass_products(actor, b, Pass.FORWARD, 1, "critic")
    if algo == "crossq":
        return out + pass_products(critic, 2 * b, Pass.FULL, k, "critic")
    if algo not in ("td3", "ddpg", "sac", "droq", "tqc"):
        raise ValueError(f"no FLOP model for {algo!r}")
    out += pass_products(critic, b, Pass.FORWARD, k, "critic")
    return out + pass_products(critic, b, Pass.FULL, k, "critic")


class Step(NamedTuple):
    critic: int  # FLOPs of the critic step (every gradient step)
    actor: int  # of the actor step (every policy_delay gradient steps)

    def per_gradient_step(self, policy_delay: int) -> float:
        return self.critic + self.actor / policy_delay


def update_flops(algo: str, s: Shapes) -> Step:
    """The matrix-multiply work of ``algo``'s critic step and actor step."""
    found = products(algo, s)
    return Step(*(sum(p.flops for p in found if p.step == step) for step in ("critic", "actor")))
