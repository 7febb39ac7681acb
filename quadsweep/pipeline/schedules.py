"""Learning-rate schedules, one trial field (``lr_schedule``, its values in
``quadsweep.pipeline.spec.LR_SCHEDULES``) on either backend.

| ``lr_schedule`` | learning rate at step t of a trial of T steps |
|---|---|
| ``constant`` | lr (SB3's, and every trial before) |
| ``linear``   | lr (1 - t / T): to 0 at the trial's last step (RL Zoo's ``lin_``) |

SB3 reads a schedule of the progress remaining (1 - t / T) at every update, and a resumed
trial learns on to the same T (``quadsweep.pipeline.train`` resumes with ``reset_num_timesteps``
off), so the schedule is one line through every checkpoint. SBX's SAC, TQC and PPO read it too;
its TD3 (and DDPG, a TD3) and its CrossQ build a plain Adam and never do: the classes of
:func:`sbx_scheduled_classes` build Adam with its learning rate injected and set it before
each training call, as SBX's SAC does for its own. CrossQ's Adam keeps its ``b1`` of 0.5,
which SBX gives only to a plain Adam."""

from __future__ import annotations

import functools

from stable_baselines3.common.utils import LinearSchedule


def learning_rate(schedule: str, rate: float) -> float | LinearSchedule:
    """The ``learning_rate`` argument of an SB3/SBX constructor under ``schedule``."""
    if schedule == "constant":
        return rate
    return LinearSchedule(float(rate), 0.0, 1.0)


@functools.cache
def sbx_scheduled_classes() -> dict[str, type]:
    """SBX's TD3, DDPG and CrossQ, made to follow their ``learning_rate`` schedule (sbx imported
    here: it is an optional extra). A constant rate trains as SBX's own classes do."""
    import jax.numpy as jnp
    import optax
    import sbx

    class _Scheduled:
        adam_kwargs: dict = {}  # what the policy gives a plain Adam, and an injected one must get

        def _setup_model(self) -> None:
            if not isinstance(self.learning_rate, float | int):
                # Before the policy is built from these (SBX pickles the policy, and so its
                # optimizer, with the model: a resumed trial keeps the injected one).
                kwargs = {**self.adam_kwargs, **(self.policy_kwargs.get("optimizer_kwargs") or {})}
                self.policy_kwargs = {
                    **self.policy_kwargs,
                    "optimizer_class": optax.inject_hyperparams(optax.adam),
                    **({"optimizer_kwargs": kwargs} if kwargs else {}),
                }
            super()._setup_model()

        def train(self, gradient_steps: int, batch_size: int) -> None:
            rate = self.lr_schedule(self._current_progress_remaining)
            # The critic follows the actor's schedule unless it has a rate of its own (SBX's SAC).
            qf_rate = self.initial_qf_learning_rate or rate
            for state, value in ((self.policy.actor_state, rate), (self.policy.qf_state, qf_rate)):
                hyper = getattr(state.opt_state, "hyperparams", None)
                if hyper is not None:  # a constant rate's plain Adam has nothing to set
                    hyper["learning_rate"] = jnp.asarray(value, dtype=hyper["learning_rate"].dtype)
            self.logger.record("train/learning_rate", rate)
            super().train(gradient_steps, batch_size)

    class ScheduledTD3(_Scheduled, sbx.TD3):
        """SBX's TD3 following its learning-rate schedule."""

    class ScheduledDDPG(_Scheduled, sbx.DDPG):
        """SBX's DDPG following its learning-rate schedule."""

    class ScheduledCrossQ(_Scheduled, sbx.CrossQ):
        """SBX's CrossQ following its learning-rate schedule."""

        adam_kwargs = {"b1": 0.5}  # sbx.crossq.policies.CrossQPolicy's, for its plain Adam

    return {"td3": ScheduledTD3, "ddpg": ScheduledDDPG, "crossq": ScheduledCrossQ}
