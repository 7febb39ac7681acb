"""Training with Stable-Baselines3: the env, the training loop with its checkpoints and
resume, and training curves: SB3's episode reward and losses plus each checkpoint's evaluation, as TensorBoard
event files under the trial's ``tensorboard/`` directory."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, configure

from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv, with_frame_stack
from quadsweep.pipeline.checkpoint import actor_of_model, add_entries
from quadsweep.pipeline.classes import algo_classes
from quadsweep.pipeline.clock import NO_TIME, TrainTime, clocks
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.resume import latest_state, load_state, save_state
from quadsweep.pipeline.spec import TRAIN_EPISODE_S, TrialSpec
from quadsweep.store.atomic import replacing
from quadsweep.store.outdir import checkpoint_file


def make_env(spec: TrialSpec) -> gym.Env:
    """The training env of a trial (frame-stacked for a ``stackK`` observation set; with the
    attitude spec's reward for ``reward: stl``, or added to the tracking reward with
    ``stl_reward_weight``, judged by the evaluation's STL preset)."""
    reward = None
    if spec.reward == "stl" or spec.stl_reward_weight:
        from quadsweep.stl.reward import StlReward

        reward = StlReward(spec.eval.stl_preset)
    env = CrazyflieAttitudeEnv(
        obs_set=spec.obs,
        condition=spec.training,
        model=spec.model,
        query_mode=spec.query_mode,
        query_class=spec.train_query_class,
        overshoot_penalty=spec.overshoot_penalty,
        overshoot_measure=spec.overshoot_measure,
        action_rate_penalty=spec.action_rate_penalty,
        reward_model=reward,
        allocation=spec.allocation,
        episode_s=TRAIN_EPISODE_S,
        flight_s=spec.train_flight_s,
        reward_model_weight=spec.stl_reward_weight or None,
    )
    return with_frame_stack(env)


def save_checkpoint(model: BaseAlgorithm, directory: Path, step: int, spec: TrialSpec) -> Path:
    """The checkpoint zip of ``step``: the model, with its actor's weights in a safe form
    (:mod:`quadsweep.pipeline.checkpoint`), written under a temporary name and renamed. What a
    resume needs is saved apart, at the next clean point (:mod:`quadsweep.pipeline.resume`)."""
    final = checkpoint_file(directory, step)
    with replacing(final, None, f"checkpoint {step}", tmp=final.with_name(f".{final.stem}.tmp.zip")) as tmp:
        model.save(tmp)
        actor = actor_of_model(model, spec.algo)
        add_entries(tmp, actor, spec.algo, spec.backend, json.loads(spec.canonical()))
    return final


# on_checkpoint(step, model, trained) -> {condition label: evaluation metrics}, logged as
# eval/...; trained: this call's training time up to the checkpoint.
OnCheckpoint = Callable[[int, BaseAlgorithm, TrainTime], dict[str, dict[str, float]] | None]
CURVE_METRICS = ("stl_score", "ok_rise", "ok_offset", "ok_overshoot", "chatter")


class _Checkpointing(BaseCallback):
    """Every ``every`` steps: save, then hand the model to ``on_checkpoint`` and log its
    evaluation beside SB3's own curves; at the start of the next rollout, save the resume
    state. A resumed trial's action noise goes on from where it was (``learn`` resets it)."""

    def __init__(
        self,
        spec: TrialSpec,
        directory: Path,
        on_checkpoint: OnCheckpoint,
        noise=None,
        until: int | None = None,
    ):
        super().__init__()
        self.spec, self.directory, self.on_checkpoint = spec, directory, on_checkpoint
        self.until = until or spec.total_steps
        self.started = clocks()
        self.outside = NO_TIME  # spent saving and evaluating, not training
        self.resume_due = False
        self.noise = noise

    def trained(self) -> TrainTime:
        return clocks().minus(self.started).minus(self.outside)

    def _on_training_start(self) -> None:
        if self.noise is not None:
            self.model.action_noise = self.noise

    def _on_step(self) -> bool:
        step = self.num_timesteps
        if step % self.spec.checkpoint_every == 0 and step <= self.spec.total_steps:
            t0 = clocks()
            trained = self.trained()
            save_checkpoint(self.model, self.directory, step, self.spec)
            for label, metrics in (self.on_checkpoint(step, self.model, trained) or {}).items():
                for name in CURVE_METRICS:
                    self.logger.record(f"eval/{name}/{label}", metrics[name])
            self.logger.dump(step)
            self.outside = self.outside.plus(clocks().minus(t0))
            self.resume_due = step < self.spec.total_steps
        # Re-creating checkpoints up to ``until`` trains to the end's schedule, and stops there.
        return step < self.until

    def _on_rollout_start(self) -> None:
        if self.resume_due:
            t0 = clocks()
            save_state(self.model, self.directory, self.num_timesteps, self.spec.algo)
            self.outside = self.outside.plus(clocks().minus(t0))
            self.resume_due = False


class Trained(NamedTuple):
    time: TrainTime  # this call's training time, checkpoint work excluded
    steps: int  # trained in this call
    resumed_at: int  # the step this call began at (0: from the start)
    note: str  # "" when a resumed trial is its uninterrupted run to the bit, else why not


def train(
    spec: TrialSpec,
    directory: Path,
    on_checkpoint: OnCheckpoint,
    threads: int = 1,
    curves: Path | None = None,
    until: int | None = None,
) -> Trained:
    """Train up to spec.total_steps (or only to the checkpoint ``until``, with the whole
    trial's schedules: what re-creates a damaged checkpoint), from the start or from the latest
    resume state in ``directory``; with ``curves``, write TensorBoard event files there (a
    resumed run adds a file)."""
    torch.set_num_threads(max(1, threads))
    at = latest_state(directory)
    cls = algo_classes(spec.backend)[spec.algo]
    if at is None:
        model, noise, note = build_model(spec, make_env(spec)), None, ""
    else:
        model, at, noise, note = load_state(cls, directory, at, spec.algo)
    at = at or 0
    remaining = spec.total_steps - at
    if remaining <= 0:
        return Trained(NO_TIME, 0, at, note)
    # A logger of our own either way: SB3's default one makes an empty SB3-<date> folder in
    # the system temp dir at every learn().
    model.set_logger(configure(str(curves), ["tensorboard"]) if curves is not None else Logger(None, []))
    callback = _Checkpointing(spec, directory, on_checkpoint, noise, until)
    model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=at == 0, progress_bar=False)
    return Trained(callback.trained(), (until or spec.total_steps) - at, at, note)
