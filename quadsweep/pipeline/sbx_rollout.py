"""SBX's policies with a cheaper step of experience collection, and the same numbers.

On this CPU a step of SBX's PPO cost about 1 ms and its updates a tenth of that (cProfile,
PPO 64x64 err3, 2026-12-21): the cost is the per-step work around the network, not the
algorithm. What SBX does on every env step, and what these policies do instead:

| SBX, every env step | here |
|---|---|
| ``jax.random.split`` outside jit (~150 us) | the same split, jitted (~13 us) |
| a jitted call on the whole ``TrainState`` (Adam's moments too) | one on the parameters alone |
| PPO: three device-to-host copies (action, log-prob, value) | one, of the three side by side |

The keys, the samples and so a whole training run are SBX's to the bit: the split is the
same function, and the networks see the same parameters and inputs
(``tests/test_sbx_rollout.py`` trains each algorithm both ways and compares them).

Imported only with the ``sbx`` extra (``quadsweep.pipeline.train.algo_classes``). The classes live at
module level because SBX pickles the policy with each checkpoint: a checkpoint names its
policy class by import path, and its ``algo`` (``quadsweep.pipeline.checkpoint.algo_of_zip``).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from sbx.crossq.policies import CrossQPolicy
from sbx.ppo.policies import PPOPolicy
from sbx.sac.policies import SACPolicy
from sbx.td3.policies import TD3Policy
from sbx.tqc.policies import TQCPolicy


@jax.jit
def _split(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    new_key, noise_key = jax.random.split(key, 2)
    return new_key, noise_key


# The apply functions are static arguments: each policy keeps one for its life, so each
# compiles once per policy.
@functools.partial(jax.jit, static_argnums=0)
def _act(apply, params, observations):
    """A deterministic actor's output: its action (TD3, DDPG)."""
    return apply(params, observations)


@functools.partial(jax.jit, static_argnums=0)
def _mode(apply, params, observations):
    return apply(params, observations).mode()


@functools.partial(jax.jit, static_argnums=0)
def _sample(apply, params, observations, key):
    return apply(params, observations).sample(seed=key)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _ppo_step(actor, critic, actor_params, critic_params, observations, key):
    """Columns: the action's dimensions, then its log-probability, then the value."""
    dist = actor(actor_params, observations)
    actions = dist.sample(seed=key)
    values = critic(critic_params, observations).flatten()
    return jnp.concatenate([actions, dist.log_prob(actions)[:, None], values[:, None]], axis=1)


class _StochasticStep:
    """The cheaper step of a policy that samples its actions (PPO, SAC, TQC, DroQ, CrossQ)."""

    def reset_noise(self, batch_size: int = 1) -> None:
        self.key, self.noise_key = _split(self.key)

    def _variables(self):
        """What the actor's apply function reads: its parameters."""
        return self.actor_state.params

    def _predict(self, observation: np.ndarray, deterministic: bool = False) -> jax.Array:
        apply, variables = self.actor_state.apply_fn, self._variables()
        if deterministic:
            return _mode(apply, variables, observation)
        if not self.use_sde:
            self.reset_noise()
        return _sample(apply, variables, observation, self.noise_key)


class FastPPOPolicy(_StochasticStep, PPOPolicy):
    """SBX's PPO policy with the cheaper step."""

    algo = "ppo"  # a checkpoint's zip records it (quadsweep.pipeline.checkpoint.algo_of_zip)

    def predict_all(self, observation: np.ndarray, key: jax.Array) -> tuple[np.ndarray, ...]:
        actor, critic = self.actor_state, self.vf_state
        packed = np.asarray(
            _ppo_step(actor.apply_fn, critic.apply_fn, actor.params, critic.params, observation, key)
        )
        dim = packed.shape[1] - 2
        return packed[:, :dim], packed[:, dim], packed[:, dim + 1]


class FastSACPolicy(_StochasticStep, SACPolicy):
    """SBX's SAC policy with the cheaper step."""

    algo = "sac"


class FastTQCPolicy(_StochasticStep, TQCPolicy):
    """SBX's TQC policy with the cheaper step."""

    algo = "tqc"


class FastDroQPolicy(FastSACPolicy):
    """SBX's SAC policy in DroQ's configuration (dropout and layer norm in its critics)."""

    algo = "droq"


class FastCrossQPolicy(_StochasticStep, CrossQPolicy):
    """SBX's CrossQ policy with the cheaper step: its actor's batch renorm layers read their
    running statistics, as SBX's own step does (``train=False``)."""

    algo = "crossq"

    def _variables(self):
        state = self.actor_state
        return {"params": state.params, "batch_stats": state.batch_stats}


class FastTD3Policy(TD3Policy):
    """SBX's TD3 (and DDPG) policy with the cheaper step."""

    algo = "td3"  # a DDPG zip reads as TD3's, as SBX's own do: the same policy class

    def _predict(self, observation: np.ndarray, deterministic: bool = True) -> jax.Array:
        state = self.actor_state
        return _act(state.apply_fn, state.params, observation)


FAST_POLICIES: dict[str, type] = {
    "ppo": FastPPOPolicy,
    "sac": FastSACPolicy,
    "td3": FastTD3Policy,
    "ddpg": FastTD3Policy,
    "crossq": FastCrossQPolicy,
    "tqc": FastTQCPolicy,
    "droq": FastDroQPolicy,
}


@functools.cache
def with_fast_policy(algo: str, cls: type) -> type:
    """``cls`` (an SBX algorithm) building ``algo``'s fast policy for ``"MlpPolicy"``."""
    aliases = {**cls.policy_aliases, "MlpPolicy": FAST_POLICIES[algo]}
    return type(cls.__name__, (cls,), {"policy_aliases": aliases, "__doc__": cls.__doc__})
