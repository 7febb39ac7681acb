"""The algorithm classes of each backend: Stable-Baselines3's on torch, SBX's on JAX (the
same API), with quadsweep's fast SBX policies (``quadsweep.pipeline.sbx_rollout``)."""

from __future__ import annotations

from stable_baselines3 import DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from quadsweep.errors import InputError
from quadsweep.pipeline.schedules import sbx_scheduled_classes

ALGO_CLASSES: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "td3": TD3, "ddpg": DDPG, "ppo": PPO}
SBX_MISSING = (
    "backend: 'sbx' needs the optional sbx extra (SBX and JAX): pip install -e '.[sbx]' "
    "(make install installs it)"
)


def algo_classes(backend: str = "sb3", fast: bool = True) -> dict[str, type[BaseAlgorithm]]:
    """The algorithm classes of a backend: SB3 on torch, or SBX (same API, on JAX). SBX's
    build ``quadsweep.pipeline.sbx_rollout``'s policies, whose env step is cheaper for the same
    numbers; ``fast=False``: SBX's own policies, the reference they are tested against."""
    if backend == "sb3":
        return ALGO_CLASSES
    try:
        import sbx
    except ImportError:
        raise InputError(SBX_MISSING) from None
    # SBX's own TD3, DDPG and CrossQ ignore a learning-rate schedule; these follow it (a
    # constant rate trains as SBX's classes do, and their checkpoints load into these). DroQ
    # is SBX's SAC in DroQ's configuration (quadsweep.pipeline.algorithms).
    classes = {"sac": sbx.SAC, "ppo": sbx.PPO, "tqc": sbx.TQC, "droq": sbx.SAC, **sbx_scheduled_classes()}
    if not fast:
        return classes
    from quadsweep.pipeline.sbx_rollout import with_fast_policy

    return {algo: with_fast_policy(algo, cls) for algo, cls in classes.items()}
