"""Gymnasium environment for learning the attitude-rate controller of a Crazyflie 2.0.

### Action space
``Box(-1, 1, (3,), float32)``: normalised (cmd_phi, cmd_theta, cmd_psi), scaled by
(400, 400, 1000) PWM. Thrust comes from PID2's altitude loop (target z = 0).

### Observation space
``Box(float32)``: the observation set's features (:mod:`quadsweep.env.observations`), a base set
(``err3``: e; ``rates_err6``: rates and e; ``rates_err_thrust7``: plus the previous
normalised thrust; ``err_int6``: e and its integral over the episode, clipped), with
``e = query - rate``, then any disturbance features (``+wind``: the air velocity the drag
sees; ``+gust``: the announced gust; ``+failure``: motor 1's loss; ``+paper``: the paper's
layout of the training condition), each with a documented scale, clipped to its bounds.
What a policy observes does not depend on what it is trained under.

### Training condition
``condition``: a condition name (``severity`` None: the model preset's default; a number;
or ``{uniform: [low, high]}`` drawn per episode), or a
:class:`quadsweep.env.conditions.TrainingDistribution` (a mixture drawn per episode). Under wind, a
training episode is a window at a random time of a 20 s gust schedule, so that it meets
gusts as often as an evaluation episode does (the ``paper`` sampler rests 1-3 s before its
first gust, longer than a 1 s training episode).

### Flights
``flight_s`` > 0: training episodes are consecutive windows of flights that long (an
evaluation's 20 s), so that training visits the states evaluation does. Within a flight, the
vehicle's state, the altitude loop (its integral, hence the thrust at its cap), the
integrated error, the previous command, the condition, motor 1's cap and the gust schedule
carry from one episode to the next. A ``multi_axis`` flight draws one query as long as the
flight (the evaluation's kind: its running-integral filter keeps the angles bounded across
windows), and each episode is its window of it; the other modes draw a query per episode. A
flight starts afresh
at the first reset, after an episode that terminated, after its last window, at a seeded
reset, and at ``reset(seed=s, options={"episode": i})``, which flies evaluation episode i's disturbances
(:meth:`CrazyflieAttitudeEnv.control_input` gives a :class:`~quadsweep.env.controllers.Controller` what it
would see, so a controller driving the env flies that episode step for step). A frame
stack (``stackK``) still starts afresh in each episode. ``flight_s`` 0 (the default):
every episode starts from a fresh reset (under wind, at a random time of its schedule).

### Allocation
``allocation``: how the commands reach the motors (:mod:`quadsweep.env.allocation`): ``mixer``, the
original platform's; or ``desaturate``, which gives the moment that a capped motor 1 cannot
make to the other three motors (it changes nothing while motor 1 is below its ceiling).

### Reward
``max(-1, -|query - (p, q, r)|_1 / (3 pi))`` after each 0.03 s control step
(:func:`quadsweep.env.reward.tracking_reward`); with ``overshoot_penalty`` w > 0, going past the
target on the current plateau's step costs 1 + w times as much (:mod:`quadsweep.env.reward`),
counted in rad/s or, with ``overshoot_measure`` ``relative``, as a share of the step; with
``action_rate_penalty`` c > 0, every step's change of the normalised commands costs
``c |a_t - a_(t-1)|_1`` rad/s of error (a_(-1) = 0), against bang-bang policies. A
``reward_model`` (:class:`quadsweep.env.reward.EpisodeReward`, e.g. the STL reward of
``quadsweep.stl.reward``) replaces it, or with ``reward_model_weight`` w adds w times its
reward to it; -1 when an episode terminates early either way.

### Starting state
z U[0, 1], u, v, w U[-1, 1], phi, theta U[-0.3, 0.3], psi U[-1, 1], p = q = r = 0, then the
condition's disturbances (:func:`quadsweep.env.conditions.sample_episode`, shared with the batch
rollout), then a new training query (``query_mode``: ``original``, ``paper`` or
``multi_axis``), all from ``self.np_random``. ``reset(seed=s, options={"episode": i})``
draws the disturbances of episode i of an evaluation seeded s instead.

### Episode end
Truncated after the episode length (1 s = 34 control steps), in a flight too. Terminated early when the
state becomes non-finite (``info["nonfinite"]``) and, outside a flight, when the rates or
velocities leave their params1 bounds or z < -1000 (``info["out_of_bounds"]``, which a flight
reports and flies on, as evaluation does). Euler angles never end an episode.

### Version history
The id's version is :data:`~quadsweep.env.params.MODEL_VERSION` (``CHANGELOG.md`` says what
each changed).
* v2: conditions with severities, the paper's wind and failure calibrated; wind training in
  windows of a 20 s gust schedule; observation sets apart from training conditions;
  allocations; flights (``flight_s``); the overshoot shaping's relative measure.
* v0: the id through model versions 1 and 2, before it followed the model's version.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from quadsweep.env.allocation import ALLOCATION_CODES, check_allocation
from quadsweep.env.conditions import (
    KINDS,
    Condition,
    SeverityRange,
    TrainingDistribution,
    episode_rng,
    sample_episode,
    single,
)
from quadsweep.env.control_step import NO_RECORD, control_step
from quadsweep.env.controllers import ControlInput
from quadsweep.env.errors import InputError
from quadsweep.env.observations import (
    check_obs_set,
    integrate_error,
    observation_kernel,
    observation_layout,
)
from quadsweep.env.params import CMD_LIMITS, CONTROL_DT, SUBSTEPS, get_preset, pack
from quadsweep.env.queries import n_control_steps, sample_training_query
from quadsweep.env.reward import (
    OVERSHOOT_MEASURES,
    EpisodeReward,
    OvershootMeasure,
    overshoot_weights,
)

WIND_SCHEDULE_S = 20.0  # a wind training episode is a window of a schedule this long


class CrazyflieAttitudeEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        obs_set: str = "err3",
        condition: str | TrainingDistribution = "nominal",
        model: str = "paper",
        severity: float | dict | None = None,
        query_mode: str | None = None,
        query_class: str = "easy",
        episode_s: float = 1.0,
        overshoot_penalty: float = 0.0,
        action_rate_penalty: float = 0.0,
        reward_model: EpisodeReward | None = None,
        allocation: str = "mixer",
        flight_s: float = 0.0,
        reward_model_weight: float | None = None,
        overshoot_measure: str = "absolute",
    ):
        self.preset = get_preset(model)
        self.allocation = check_allocation(allocation)
        self._allocate = ALLOCATION_CODES[self.allocation]
        self.obs_set = check_obs_set(obs_set, model)
        if isinstance(condition, TrainingDistribution):
            self.training = condition
        else:
            self.training = single(condition, severity, "severity")
        self.condition = "mixture" if self.training.is_mixture else self.training.members[0].name
        # The severity of a fixed condition (None when drawn per episode).
        first = self.training.members[0]
        drawn = self.training.is_mixture or isinstance(first.severity, SeverityRange)
        self.severity = None if drawn else Condition(first.name, first.severity).resolved(self.preset)
        self.query_mode = query_mode or self.preset.train_query_mode
        self.query_class = query_class
        self.episode_s = float(episode_s)
        self.overshoot_penalty = float(overshoot_penalty)
        self.action_rate_penalty = float(action_rate_penalty)
        if not self.action_rate_penalty >= 0:
            raise InputError(f"action_rate_penalty: expected a weight >= 0, got {action_rate_penalty!r}")
        self.reward_model = reward_model  # None: the tracking reward (quadsweep.env.reward)
        # None: the model's reward replaces the tracking reward; w: the tracking reward + w x it.
        self.reward_model_weight = None if reward_model_weight is None else float(reward_model_weight)
        if self.reward_model_weight is not None and not self.reward_model_weight > 0:
            raise InputError(f"reward_model_weight: expected a weight > 0, got {reward_model_weight!r}")
        if not self.overshoot_penalty >= 0:
            raise InputError(f"overshoot_penalty: expected a weight >= 0, got {overshoot_penalty!r}")
        if overshoot_measure not in OVERSHOOT_MEASURES:
            raise InputError(
                f"overshoot_measure: unknown value {overshoot_measure!r}; "
                f"expected one of {', '.join(OVERSHOOT_MEASURES)}"
            )
        self.overshoot_measure = OvershootMeasure(overshoot_measure)
        if not self.episode_s > 0:
            raise InputError(f"episode_s: expected a positive duration, got {episode_s!r}")
        sample_training_query(np.random.default_rng(0), self.query_mode, 0.1, query_class)
        self._n_steps = n_control_steps(self.episode_s)
        self.flight_s = float(flight_s)
        if not (self.flight_s == 0 or self.flight_s >= self.episode_s):
            raise InputError(
                f"flight_s: expected 0 (every episode afresh) or a flight at least one episode "
                f"({self.episode_s:g} s) long, got {flight_s!r}"
            )
        # Windows per flight: enough to cover the flight's control steps.
        flight_steps = n_control_steps(self.flight_s) - 1 if self.flight_s else 0
        self._flight_windows = -(-flight_steps // self._n_steps)
        self._window = -1  # the current episode's window in its flight; -1: the next reset starts one
        self._flight_query: np.ndarray | None = None  # a multi_axis flight's query, all its windows
        self._window_steps = max(n_control_steps(WIND_SCHEDULE_S) - self._n_steps, 1)
        self._P = pack(self.preset.params)
        self._ground = float(self.preset.params.drag_ground_velocity)
        self.layout = observation_layout(obs_set, self.condition)
        # One frame; with_frame_stack() wraps the env in Gymnasium's stack for stackK layouts.
        self.observation_space = gym.spaces.Box(self.layout.low, self.layout.high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self._scale = np.asarray(CMD_LIMITS)
        self._obs = np.zeros((1, self.layout.frame_dim), dtype=np.float32)
        self._prev_cmd = np.zeros((1, 3))  # the previous normalised attitude command
        self._cmd = np.zeros((1, 4))
        self._alt = np.zeros(2)  # altitude loop: integral, previous error
        self._thrust = np.zeros(1)
        self._integral = np.zeros((1, 3))  # the integrated error, reset every episode or flight
        # The integral before the last step's error: in a flight, the next episode's query
        # judges that sample instead.
        self._integral_before = np.zeros((1, 3))
        self._flags = np.ones(2, dtype=np.bool_)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        episode = (options or {}).get("episode")
        continuing = seed is None and episode is None and 0 <= self._window < self._flight_windows - 1
        if self.flight_s and continuing:
            self._window += 1
            name, severity = self._flight_condition
            self._integral[:] = self._integral_before  # the new query's first error replaces the old one's
        else:
            name, severity = self._start_flight(episode, seed)
        offset = self._offset + max(self._window, 0) * self._n_steps
        self._wind = np.ascontiguousarray(self._flight_wind[:, offset * SUBSTEPS :])
        self._gust = np.ascontiguousarray(self._flight_gust[offset:])
        if self._flight_query is not None:  # one query for the whole flight, cut into windows
            start = self._window * self._n_steps
            self._query = self._flight_query[start : start + self._n_steps + 1]
            # A plateau that began in an earlier window keeps its own step (sign and size): the
            # rates at the window's start, already near its value, would give it a random one.
            self._overshoot_weight = self._flight_overshoot_weight[start : start + self._n_steps + 1]
        else:
            query = self._training_query(name, self.episode_s)
            self._query = np.concatenate([query, query[-1:]])
            self._overshoot_weight = overshoot_weights(
                self._query, self._state[0, 7:10], self.overshoot_measure
            )
        if self.reward_model is not None:
            self.reward_model.reset(self._query, CONTROL_DT)
        self._k = 0
        self._flags[:] = (True, False)
        integrate_error(self._state, self._query[0:1], self._integral)
        observation_kernel(
            self._state,
            self._query[0:1],
            self._thrust,
            self._integral,
            self._factor,
            self._gust[0:1],
            self._wind[:, 0],
            self._ground,
            self._prev_cmd,
            self.layout.codes,
            self.layout.low,
            self.layout.high,
            self._obs,
        )
        info = {"failure_factor": float(self._factor[0]), "condition": name, "severity": severity}
        if self.flight_s:
            info["window"] = self._window
        return self._obs[0].copy(), info

    def _start_flight(self, episode: int | None, seed: int | None) -> tuple[str, float]:
        """Draw a new flight (or, with ``flight_s`` 0, a fresh episode): its condition, start
        state and disturbances; zero every memory. Returns the condition and severity."""
        rng = self.np_random if episode is None else episode_rng(0 if seed is None else seed, episode)
        name, severity = self.training.draw(rng, self.preset)
        if self.flight_s:
            self._window, self._offset = 0, 0
            n_ctl = self._flight_windows * self._n_steps + 1
        else:
            # Under wind, fresh training episodes start at a random time of a longer gust
            # schedule; an evaluation episode (options["episode"]) starts at its beginning.
            fresh_wind = name == "wind" and episode is None
            self._offset = int(rng.integers(self._window_steps)) if fresh_wind else 0
            n_ctl = self._offset + self._n_steps + 1  # one control row past the end, for the last observation
        dist = sample_episode(rng, name, severity, self.preset, n_ctl, n_ctl * SUBSTEPS)
        self._flight_query = None
        if self.flight_s and self.query_mode == "multi_axis":
            self._flight_query = self._training_query(name, (n_ctl - 1) * CONTROL_DT)
        self._flight_condition = (name, severity)
        self._state = dist.initial_state[None, :].copy()
        if self._flight_query is not None:
            self._flight_overshoot_weight = overshoot_weights(
                self._flight_query, self._state[0, 7:10], self.overshoot_measure
            )
        self._factor = np.array([dist.failure_factor])
        self._flight_wind = dist.wind[None]
        self._flight_gust = dist.features
        self._aero = KINDS[name].aero
        self._alt[:] = 0.0
        self._thrust[0] = 0.0
        self._integral[:] = 0.0
        self._prev_cmd[:] = 0.0
        return name, severity

    def _training_query(self, condition: str, horizon: float) -> np.ndarray:
        query = sample_training_query(self.np_random, self.query_mode, horizon, self.query_class)
        if condition == "motor_failure" and self.preset.failure_zero_yaw_query:
            query[:, 2] = 0.0
        return query

    @property
    def episode_steps(self) -> int:
        """Control steps of one training episode (34 for 1 s)."""
        return self._n_steps

    def control_input(self) -> ControlInput:
        """What a :class:`~quadsweep.env.controllers.Controller` would see at this step of an
        evaluation flying the same episode (copies)."""
        k = self._k
        return ControlInput(
            (k + max(self._window, 0) * self._n_steps) * CONTROL_DT,
            self._state.copy(),
            self._query[k : k + 1].copy(),
            self._thrust.copy(),
            self._factor.copy(),
            self._gust[k : k + 1].copy(),
            self._wind[:, k * SUBSTEPS].copy(),
        )

    def commands(self) -> np.ndarray:
        """The PWM commands [thrust, phi, theta, psi] of the last step, after the allocation."""
        return self._cmd[0].copy()

    def step(self, action):
        k = self._k
        j = (k + 1) * SUBSTEPS
        if self.flight_s:
            self._integral_before[:] = self._integral
        reward = control_step(
            self._state,
            np.asarray(action, dtype=np.float64),
            self._scale,
            self._query[k],
            self._overshoot_weight[k],
            self.overshoot_penalty,
            self.action_rate_penalty,
            self._query[k + 1 : k + 2],
            self._gust[k + 1 : k + 2],
            self._wind[:, j],
            self._ground,
            self._prev_cmd,
            self._alt,
            self._thrust,
            self._integral,
            self._factor,
            self._aero,
            self._wind,
            k * SUBSTEPS,
            self._P,
            self.layout.codes,
            self.layout.low,
            self.layout.high,
            self._obs,
            self._cmd,
            self._flags,
            self._allocate,
            *NO_RECORD,
        )
        if self.reward_model is not None:  # the sample after the step: its rates, its query
            model_reward = self.reward_model(k + 1, self._state[0, 7:10], self._query[k + 1])
            w = self.reward_model_weight
            reward = model_reward if w is None else reward + w * model_reward
        self._k = k + 1
        nonfinite = not self._flags[0]
        oob = bool(self._flags[1])
        # In a flight, as in evaluation, leaving the bounds ends nothing: an evaluation episode
        # flies on (a falling vehicle passes 30 m/s in most of PID2's), and its states count.
        terminated = nonfinite or (oob and not self.flight_s)
        truncated = (not terminated) and self._k >= self._n_steps
        if terminated:
            self._window = -1  # the flight ends with the episode
        info = {"out_of_bounds": oob, "nonfinite": nonfinite, "t": self._k * CONTROL_DT}
        return self._obs[0].copy(), (-1.0 if terminated else reward), terminated, truncated, info


def with_frame_stack(env: CrazyflieAttitudeEnv) -> gym.Env:
    """The env as a policy with a ``stackK`` layout sees it: Gymnasium's frame stack (padded
    with the episode's first frame), flattened; the env itself when K is 1."""
    k = env.layout.stack
    if k == 1:
        return env
    from gymnasium.wrappers import FlattenObservation, FrameStackObservation

    return FlattenObservation(FrameStackObservation(env, k, padding_type="reset"))
