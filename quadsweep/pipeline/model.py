"""The model a trial trains: its algorithm's class on either backend, SB3's defaults wherever
SBX's differ, the grid's hyperparameters over them (checked against the constructor before
any training starts), its networks, learning-rate schedule and action noise."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

from quadsweep.pipeline.algorithms import POLICY_HYPERPARAMS, algorithm
from quadsweep.pipeline.classes import ALGO_CLASSES, algo_classes
from quadsweep.pipeline.hyperparam_names import check_hyperparam_names
from quadsweep.pipeline.schedules import learning_rate
from quadsweep.pipeline.spec import TrialSpec


def sb3_defaults_for(backend: str, algo: str) -> dict[str, Any]:
    """SB3's constructor defaults where the backend's class sets another: ``backend`` changes
    the framework, not the recipe. SBX's TD3 and DDPG default to a learning rate of 3e-4
    where SB3's use 1e-3, which alone cost TD3 8 points of the mean OK at 45,000 steps
    (bench/quality.py). Read from both signatures, so a release that moves one is followed."""
    if backend == "sb3" or algo not in ALGO_CLASSES:
        return {}  # an algorithm SB3 does not have trains with SBX's defaults
    ours = inspect.signature(ALGO_CLASSES[algo].__init__).parameters
    theirs = inspect.signature(algo_classes(backend)[algo].__init__).parameters
    defaults = {
        name: p.default
        for name, p in ours.items()
        if name in theirs and p.default is not p.empty and p.default != theirs[name].default
    }
    # SBX's DDPG gives its critic a rate of its own (1e-3) where SB3's trains both networks at
    # learning_rate: None makes SBX's critic follow the actor's rate and its schedule.
    qf = theirs.get("qf_learning_rate")
    if qf is not None and qf.default is not None and "qf_learning_rate" not in ours:
        defaults["qf_learning_rate"] = None
    return defaults


def _relu(backend: str):
    if backend == "sb3":
        return torch.nn.ReLU
    import flax.linen

    return flax.linen.relu


def check_hyperparams(spec: TrialSpec) -> None:
    """Unknown hyperparameters are reported before any training starts: checked against the
    constructor's own signature (a grid is checked against its table)."""
    check_hyperparam_names(spec.algo, spec.backend, spec.hyperparams, reference=True)


def build_model(spec: TrialSpec, env, fast: bool = True) -> BaseAlgorithm:
    """A fresh model: ReLU MLP of spec.layers, gamma 0.99, SB3's defaults otherwise (on
    either backend), the grid's hyperparameters over them (``fast``: as
    :func:`algo_classes`)."""
    check_hyperparams(spec)
    algo = algorithm(spec.algo)
    given = dict(spec.hyperparams)
    policy = {**algo.policy, **{k: given.pop(k) for k in list(given) if k in POLICY_HYPERPARAMS}}
    critic = policy.pop("critic_layers", algo.critic)
    net_arch = list(spec.layers) if critic is None else {"pi": list(spec.layers), "qf": list(critic)}
    # A fresh dict each time: SB3's off-policy algorithms mutate the policy_kwargs they get.
    policy_kwargs = {"net_arch": net_arch, "activation_fn": _relu(spec.backend), **policy}
    kwargs = {**sb3_defaults_for(spec.backend, spec.algo), **algo.defaults, "gamma": 0.99, **given}
    cls = algo_classes(spec.backend, fast)[spec.algo]
    if spec.lr_schedule != "constant":
        rate = kwargs.get(
            "learning_rate", inspect.signature(cls.__init__).parameters["learning_rate"].default
        )
        kwargs["learning_rate"] = learning_rate(spec.lr_schedule, rate)
    noise = action_noise(spec)
    if noise is not None:
        kwargs["action_noise"] = noise
    return cls(
        "MlpPolicy", env, policy_kwargs=policy_kwargs, seed=spec.seed, device="cpu", verbose=0, **kwargs
    )


def action_noise(spec: TrialSpec):
    noise = spec.noise
    if noise is None:
        return None
    mean, sigma = np.zeros(3), noise.sigma * np.ones(3)
    if noise.kind == "ou":
        return OrnsteinUhlenbeckActionNoise(mean, sigma)
    return NormalActionNoise(mean, sigma)
