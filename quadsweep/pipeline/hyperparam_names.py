"""The hyperparameter names each algorithm's constructor takes, per backend, as a table: a grid
is checked against it without importing torch, JAX or either library, so that ``sweep run``
and its dry run start without them (the driver never trains). The constructors' signatures
are the reference (:func:`signature_names`); ``tests/test_hyperparam_names.py`` holds the
table equal to them for the installed versions, and a trial checks its own against them again
before it trains (``quadsweep.pipeline.model.build_model``)."""

from __future__ import annotations

import importlib.util

from quadsweep.errors import InputError
from quadsweep.pipeline.algorithms import POLICY_HYPERPARAMS

MANAGED = frozenset({"policy_kwargs", "seed", "device", "action_noise", "verbose"})  # quadsweep sets them

# The arguments the off-policy constructors share, then what each backend and algorithm adds.
_OFF_POLICY = frozenset(
    "_init_setup_model action_noise batch_size buffer_size device gamma gradient_steps learning_rate "
    "learning_starts n_steps policy_kwargs replay_buffer_class replay_buffer_kwargs seed tau "
    "tensorboard_log train_freq verbose".split()
)
_SB3_OFF = _OFF_POLICY | {"optimize_memory_usage"}
_SBX_OFF = _OFF_POLICY | {"qf_learning_rate"}
_TD3 = frozenset({"policy_delay", "stats_window_size", "target_noise_clip", "target_policy_noise"})
_SAC = frozenset(
    {"ent_coef", "sde_sample_freq", "stats_window_size", "target_entropy", "use_sde", "use_sde_at_warmup"}
)
_SBX_SAC = _SBX_OFF | _SAC | {"param_resets", "policy_delay"}
_PPO = frozenset(
    "_init_setup_model batch_size clip_range clip_range_vf device ent_coef gae_lambda gamma "
    "learning_rate max_grad_norm n_epochs n_steps normalize_advantage policy_kwargs "
    "rollout_buffer_class rollout_buffer_kwargs sde_sample_freq seed target_kl tensorboard_log "
    "use_sde verbose vf_coef".split()
)

ACCEPTED: dict[tuple[str, str], frozenset[str]] = {
    ("sb3", "sac"): _SB3_OFF | _SAC | {"target_update_interval"},
    ("sb3", "td3"): _SB3_OFF | _TD3,
    ("sb3", "ddpg"): _SB3_OFF,
    ("sb3", "ppo"): _PPO | {"stats_window_size"},
    ("sbx", "sac"): _SBX_SAC,
    ("sbx", "ppo"): _PPO,
    ("sbx", "tqc"): _SBX_SAC | {"top_quantiles_to_drop_per_net"},
    ("sbx", "droq"): _SBX_SAC,
    ("sbx", "td3"): _SBX_OFF | _TD3 | {"param_resets"},
    ("sbx", "ddpg"): _SBX_OFF,
    ("sbx", "crossq"): _SBX_SAC - {"tau"},
}


def signature_names(backend: str, algo: str) -> frozenset[str]:
    """The reference: the arguments of the algorithm class's constructor (imports it)."""
    import inspect

    from quadsweep.pipeline.classes import algo_classes

    cls = algo_classes(backend)[algo]
    return frozenset(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}


def check_hyperparam_names(algo: str, backend: str, names, reference: bool = False) -> None:
    """Each name must be an argument of the algorithm's constructor that quadsweep does not
    set itself; else bad input naming ``hyperparams.<algo>.<name>``. From the table, unless
    ``reference`` (the constructor's signature itself)."""
    if backend == "sbx" and importlib.util.find_spec("sbx") is None:
        from quadsweep.pipeline.classes import SBX_MISSING

        raise InputError(SBX_MISSING)
    accepted = set(signature_names(backend, algo) if reference else ACCEPTED[backend, algo])
    accepted |= {name for name, algos in POLICY_HYPERPARAMS.items() if algo in algos}
    for key in names:
        if key not in accepted or key in MANAGED:
            raise InputError(
                f"hyperparams.{algo}.{key}: unknown or managed by quadsweep; "
                f"expected one of {', '.join(sorted(accepted - MANAGED))}"
            )
