"""The algorithms of the grid's ``algo`` axis, in one table: what each is, on which backend it
runs, how it explores, and what its deterministic actor is.

| algo | backends | paper | explores by | deterministic actor |
|---|---|---|---|---|
| ``sac`` | sb3, sbx | Haarnoja et al. 2018 | its sampled policy | tanh of the mean |
| ``td3`` | sb3, sbx | Fujimoto et al. 2018 | action noise (normal 0.1) | the policy |
| ``ddpg`` | sb3, sbx | Lillicrap et al. 2016 | action noise (OU 0.5, the original's) | the policy |
| ``ppo`` | sb3, sbx | Schulman et al. 2017 | its sampled policy | the mean, clipped |
| ``crossq`` | sbx | Bhatt et al. 2024 | its sampled policy | tanh of the mean, batch renorm folded in |
| ``tqc`` | sbx | Kuznetsov et al. 2020 | its sampled policy | tanh of the mean |
| ``droq`` | sbx | Hiraoka et al. 2022 | its sampled policy | tanh of the mean |

DroQ is SBX's SAC in DroQ's configuration (SBX ships it so since 0.16): dropout 0.01 and
layer norm in the critics, 20 updates per env step and an actor update every 20.
``DROQ_DEFAULTS`` and ``DROQ_POLICY`` hold it; the grid's hyperparameters go over it.

Every other default is SB3's, or SBX's for the algorithms SB3 does not have (CrossQ's
1024x1024 critics, its policy delay of 3, its learning rate of 1e-3;
:func:`quadsweep.pipeline.train.sb3_defaults_for`). Pure data: the grid reads this table
without importing SB3, SBX or JAX.
"""

from __future__ import annotations

from enum import StrEnum
from types import MappingProxyType
from typing import NamedTuple


class ActorKind(StrEnum):
    """What a policy's deterministic action is (:mod:`quadsweep.pipeline.checkpoint`)."""

    DETERMINISTIC = "deterministic"  # a tanh-squashed MLP (TD3, DDPG)
    SQUASHED_GAUSSIAN = "squashed_gaussian"  # tanh of a Gaussian's mean head (SAC, TQC, DroQ)
    RENORMED_GAUSSIAN = "renormed_gaussian"  # the same, with batch renorm layers (CrossQ)
    GAUSSIAN_MEAN = "gaussian_mean"  # a Gaussian's mean, unsquashed (PPO)


class Algorithm(NamedTuple):
    name: str
    backends: tuple[str, ...]
    off_policy: bool
    actor: ActorKind
    # The action noise it explores with by default, (kind, sigma); None: its policy samples
    # its actions, and ``action_noise`` does not apply to it.
    noise: tuple[str, float] | None
    # SAC and PPO accept an ``action_noise`` and train without it, as they always did: stored
    # trials that name one keep loading, under their ids. The others refuse it.
    noise_ignored: bool = False
    # Its critics' hidden widths when the grid gives no ``critic_layers``; None: ``layers``.
    critic: tuple[int, ...] | None = None
    # Constructor and policy arguments over the backend's defaults (DroQ's configuration).
    defaults: MappingProxyType = MappingProxyType({})
    policy: MappingProxyType = MappingProxyType({})


DROQ_DEFAULTS = MappingProxyType({"gradient_steps": 20, "policy_delay": 20})
DROQ_POLICY = MappingProxyType({"dropout_rate": 0.01, "layer_norm": True})
BOTH = ("sb3", "sbx")

TABLE: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("sac", BOTH, True, ActorKind.SQUASHED_GAUSSIAN, None, noise_ignored=True),
        Algorithm("td3", BOTH, True, ActorKind.DETERMINISTIC, ("normal", 0.1)),
        Algorithm("ddpg", BOTH, True, ActorKind.DETERMINISTIC, ("ou", 0.5)),
        Algorithm("ppo", BOTH, False, ActorKind.GAUSSIAN_MEAN, None, noise_ignored=True),
        Algorithm("crossq", ("sbx",), True, ActorKind.RENORMED_GAUSSIAN, None, critic=(1024, 1024)),
        Algorithm("tqc", ("sbx",), True, ActorKind.SQUASHED_GAUSSIAN, None),
        Algorithm(
            "droq", ("sbx",), True, ActorKind.SQUASHED_GAUSSIAN, None,
            defaults=DROQ_DEFAULTS, policy=DROQ_POLICY,
        ),
    )
}
ALGORITHMS = tuple(TABLE)
OFF_POLICY = tuple(a.name for a in TABLE.values() if a.off_policy)
DEFAULT_NOISE = {a.name: a.noise for a in TABLE.values() if a.noise is not None}
# Policy arguments that a grid may set through ``hyperparams.<algo>`` (quadsweep builds
# ``policy_kwargs`` itself): the critics' widths, the regularisers DroQ is made of, and
# CrossQ's batch renormalisation.
POLICY_HYPERPARAMS = {
    "critic_layers": OFF_POLICY,
    "dropout_rate": ("droq", "crossq", "tqc"),
    "layer_norm": ("droq", "crossq", "tqc"),
    "batch_norm": ("crossq",),  # in its critics
    "batch_norm_actor": ("crossq",),
}
FLAGS = ("layer_norm", "batch_norm", "batch_norm_actor")


def algorithm(name: str) -> Algorithm:
    return TABLE[name]


def check_policy_hyperparams(algo: str, hyperparams: dict) -> None:
    """The values of the policy arguments among ``hyperparams.<algo>`` (their names are
    checked against the algorithm's constructor in :mod:`quadsweep.pipeline.train`)."""
    from quadsweep.errors import InputError, expect_int, expect_number

    where = f"hyperparams.{algo}"
    if "critic_layers" in hyperparams:
        widths = hyperparams["critic_layers"]
        if not isinstance(widths, list | tuple) or not widths:
            raise InputError(f"{where}.critic_layers: expected a non-empty list of widths, got {widths!r}")
        for i, w in enumerate(widths):
            expect_int(w, f"{where}.critic_layers[{i}]", 1, "a positive width")
    if "dropout_rate" in hyperparams:
        rate = expect_number(hyperparams["dropout_rate"], f"{where}.dropout_rate", 0, "a rate in [0, 1)")
        if rate >= 1:
            raise InputError(f"{where}.dropout_rate: expected a rate in [0, 1), got {rate!r}")
    for flag in FLAGS:
        if flag in hyperparams and not isinstance(hyperparams[flag], bool):
            raise InputError(f"{where}.{flag}: expected true or false, got {hyperparams[flag]!r}")
