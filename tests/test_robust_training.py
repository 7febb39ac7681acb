"""Training under non-nominal contexts: observation sets apart from training conditions, their
features' scales, training distributions (severity ranges, mixtures) drawn per episode, wind
training episodes that meet gusts, trial identity, and bad input."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import SHIPPED_GRIDS

from quadsweep.env.conditions import SeverityRange, parse_mixture, single
from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv
from quadsweep.env.observations import (
    _CODE_BOUNDS,
    TOKENS,
    observation_layout,
    observation_reference,
)
from quadsweep.env.params import SUBSTEPS, THRUST_MAX, get_preset
from quadsweep.env.pid import PIDController
from quadsweep.env.queries import sample_queries
from quadsweep.env.reward import OvershootMeasure, overshoot_weights, plateau_steps
from quadsweep.env.rollout import rollout
from quadsweep.errors import input_errors
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.sweep.grid import GridError, load_grid, parse_grid

ROOT = Path(__file__).resolve().parents[1]

# sha256 of the sorted ids of each shipped grid's trials not trained under wind, computed
# before observation sets were separated from training conditions (wind-trained trials mean
# something new: their training episodes meet gusts, so their ids changed on purpose).
SHIPPED_IDS = {
    "paper": (282, "e10c451bed4c4f8d"),
    "paper-level": (25, "ee76f119bc260073"),
    "paper-protocol": (62, "2e3ecb2dbf03e599"),
    "smoke": (6, "d7c514f2fdd3b5ed"),
    "robustness": (3, "1615c9e1e41736b3"),
    "pruning-best-point": (4, "2b21f48170085098"),
}


@pytest.mark.parametrize("name", sorted(SHIPPED_IDS))
def test_old_grids_keep_their_trial_ids(name):
    grid = load_grid(SHIPPED_GRIDS[name])
    ids = sorted(t.trial_id for t in grid.all_trials if t.train_condition != "wind")
    assert (len(ids), hashlib.sha256("\n".join(ids).encode()).hexdigest()[:16]) == SHIPPED_IDS[name]


def test_what_a_trial_observes_and_trains_under_are_part_of_its_id():
    ids = {
        TrialSpec(algo="td3", obs=obs, train_condition=cond).trial_id
        for obs in ("err3", "err3+paper", "err3+wind", "err3+failure", "err3+wind+failure")
        for cond in ("motor_failure", "wind")
    }
    assert len(ids) == 10
    # nominal: +paper adds nothing, and is the same trial as the base set alone
    assert TrialSpec(algo="td3", obs="err3+paper").trial_id == TrialSpec(algo="td3").trial_id
    mix = {"nominal": 0.5, "motor_failure": 0.25, "wind": 0.25}
    a = TrialSpec(algo="td3", train_condition="mixture", train_mixture=mix)
    b = TrialSpec(algo="td3", train_condition="mixture", train_mixture={**mix, "wind": 0.5})
    c = TrialSpec(algo="td3", train_condition="wind", train_severity={"uniform": [0, 3]})
    d = TrialSpec(algo="td3", train_condition="wind", train_severity=3.0)
    assert len({a.trial_id, b.trial_id, c.trial_id, d.trial_id}) == 4
    assert json.loads(d.canonical())["wind_window"] >= 2  # wind-trained: the window's version


def test_the_training_query_class_is_part_of_the_id_and_shapes_the_training_queries():
    from quadsweep.pipeline.train import make_env

    easy = TrialSpec(algo="td3", query_mode="multi_axis")
    medium = TrialSpec(algo="td3", query_mode="multi_axis", train_query_class="medium")
    assert easy.trial_id == TrialSpec(algo="td3", query_mode="multi_axis", train_query_class="easy").trial_id
    assert medium.trial_id != easy.trial_id and "train_query_class" not in json.loads(easy.canonical())

    def largest_step(spec: TrialSpec) -> float:
        env = make_env(spec).unwrapped
        env.reset(seed=3)
        steps = []
        for _ in range(40):
            env.reset()
            steps.append(np.abs(np.diff(env._query, axis=0)).max())
        return max(steps)

    # easy plateaus move by at most 0.3 rad/s, medium ones by up to 0.6 (quadsweep.env.queries)
    assert largest_step(easy) <= 0.3 + 1e-9 < largest_step(medium) <= 0.6 + 1e-9


def test_reward_shaping_fields_are_axes_too_and_keep_the_ids_of_the_top_level_spelling():
    rewards = load_grid(SHIPPED_GRIDS["rewards"])
    robust = load_grid(ROOT / "grids" / "robust.yaml")
    assert sorted((t.reward, t.overshoot_penalty) for t in rewards.trials) == sorted(
        [("tracking", 0.0)] * 5 + [("tracking", 2.0)] * 5 + [("stl", 0.0)] * 5
    )
    # the recipe's shaping, spelled as an axis, is robust.yaml's nominal recipe, trial for trial
    shaped = {t.trial_id for t in rewards.trials if t.overshoot_penalty == 2.0}
    assert shaped == {t.trial_id for t in robust.trials if t.train_condition == "nominal"}
    base = {"name": "r", "axes": {"algo": ["td3"], "overshoot_penalty": [2]}, "query_mode": "multi_axis"}
    top = {**base, "axes": {"algo": ["td3"]}, "overshoot_penalty": 2.0}
    assert parse_grid(base).trials[0].trial_id == parse_grid(top).trials[0].trial_id  # 2 and 2.0 alike
    with pytest.raises(GridError, match=r"^axes.overshoot_penalty: also given at the top level"):
        parse_grid({**base, "overshoot_penalty": 1.0})
    with pytest.raises(GridError, match=r"^axes.reward\[0\]: unknown value 'sparse'"):
        parse_grid({**base, "axes": {"algo": ["td3"], "reward": ["sparse"]}})


def test_a_stored_legacy_spec_reads_as_the_paper_layout_with_its_id():
    legacy = TrialSpec(algo="sac", obs="err3+paper", train_condition="motor_failure")
    stored = json.loads(legacy.canonical())
    assert stored["obs"] == "err3" and "obs_layout" not in stored
    back = TrialSpec.from_stored(stored)
    assert back.obs == "err3+paper" and back.trial_id == legacy.trial_id
    new = TrialSpec(algo="sac", obs="err3", train_condition="motor_failure")
    again = TrialSpec.from_stored(json.loads(new.canonical()))
    assert again.obs == "err3" and again.trial_id == new.trial_id


def _features(layout, trace, model: str) -> np.ndarray:
    """The layout's unclipped features at every control step of a trace [N * K, dim]."""
    ground = float(get_preset(model).params.drag_ground_velocity)
    state = trace.state[:, ::SUBSTEPS].reshape(-1, 10)
    n = state.shape[0]
    wide = layout._replace(low=np.full(layout.dim, -np.inf), high=np.full(layout.dim, np.inf))
    gust = np.zeros((n, 4))
    return observation_reference(
        wide,
        state,
        trace.query[:, ::SUBSTEPS].reshape(-1, 3),
        trace.commands[:, ::SUBSTEPS, 0].reshape(-1) / THRUST_MAX,
        np.zeros((n, 3)),
        np.repeat(trace.failure_factor, trace.state[:, ::SUBSTEPS].shape[1]),
        gust,
        trace.wind[:, ::SUBSTEPS].reshape(-1, 3),
        ground,
    )


@pytest.mark.parametrize("condition", ["nominal", "motor_failure", "wind"])
def test_each_disturbance_feature_stays_within_its_documented_scale(condition):
    """Over 100 seeded 20 s episodes of PID2, the wind and failure features never reach their
    clip bounds (the scale keeps them within about +-1-10), and read calm when nominal."""
    q = sample_queries(7, 100)
    trace = rollout(PIDController("pid2"), q, condition, "paper", seed=7)
    layout = observation_layout("err3+wind+failure+thrust")
    f = _features(layout, trace, "paper")
    for tok in ("wind", "failure", "thrust"):
        cols = [list(layout.codes).index(c) for c in TOKENS[tok]]
        low, high = _CODE_BOUNDS[list(TOKENS[tok])].T
        values = f[:, cols]
        assert np.all(values >= low) and np.all(values <= high), tok  # never clipped
        assert np.abs(values).max() < 10.0
        if condition == "nominal" and tok != "thrust":
            assert not values.any()
    if condition == "wind":  # the gusts move the wind features by about one unit (3 m/s)
        assert 0.3 < np.abs(f[:, 3:6]).max() <= 1.0 + 1e-9
    if condition == "motor_failure":
        np.testing.assert_allclose(f[:, 6], 0.2)
    # the thrust feature is the loop's command over its cap: hover at 0.9, often at the cap
    thrust = f[:, 7]
    assert (np.abs(thrust - 0.9) < 0.01).any() and (thrust == 1.0).any()


def test_wind_training_episodes_meet_gusts_as_evaluation_episodes_do():
    """A training episode is a 1 s window at a random time of a 20 s schedule: the fraction of
    time in a gust is that of 20 s evaluation episodes (about 1/3 for the paper sampler),
    where windows at t = 0 met almost none (the first gust comes after 1-3 s of rest)."""
    e = CrazyflieAttitudeEnv(condition="wind")
    e.reset(seed=0)
    gusty = []
    for _ in range(300):
        e.reset()
        gusty.append(np.linalg.norm(e._wind[0, : 34 * SUBSTEPS], axis=1) > 0)
    train_fraction = np.mean(gusty)
    trace = rollout(PIDController("pid2"), sample_queries(0, 50), "wind", "paper", seed=0)
    eval_fraction = np.mean(np.linalg.norm(trace.wind, axis=2) > 0)
    assert 0.15 < eval_fraction < 0.5
    assert abs(train_fraction - eval_fraction) < 0.08


def test_a_training_distribution_is_labelled_by_its_members_weights_and_severities():
    """The label a report names a recipe by: a default severity is left out, another is not."""
    paper = get_preset("paper")
    assert single("wind").label(paper) == "wind"
    assert single("wind", 1.5).label(paper) == "wind@1.5"
    assert single("motor_failure", {"uniform": [0, 0.2]}).label(paper) == "motor_failure@0-0.2"
    members = {"nominal": 0.5, "wind": {"weight": 0.25, "severity": 1.5}, "motor_failure": 0.25}
    mix = parse_mixture(members, "m")
    assert mix.label(paper) == "nominal 0.5 + wind@1.5 0.25 + motor_failure 0.25"


def test_a_mixture_draws_its_conditions_per_episode_with_its_weights_and_its_seed():
    mix = parse_mixture(
        {"nominal": 0.5, "motor_failure": 0.25, "wind": {"weight": 0.25, "severity": {"uniform": [1, 2]}}},
        "m",
    )

    def draws(seed):
        e = CrazyflieAttitudeEnv(obs_set="err3+wind+failure", condition=mix)
        out = []
        for i in range(400):
            _, info = e.reset(seed=seed if i == 0 else None)
            out.append((info["condition"], info["severity"], e._factor[0], bool(e._wind.any())))
        return out

    a = draws(1)
    assert a == draws(1) and a != draws(2)
    names = [d[0] for d in a]
    for name, weight in (("nominal", 0.5), ("motor_failure", 0.25), ("wind", 0.25)):
        assert abs(names.count(name) / len(names) - weight) < 0.07
    for name, severity, factor, windy in a:  # each episode is what it says
        assert (factor < 1.0) == (name == "motor_failure")
        if name == "wind":
            assert 1.0 <= severity <= 2.0
        else:
            assert not windy
    winds = [d[1] for d in a if d[0] == "wind"]
    assert len(set(winds)) == len(winds)  # the severity is drawn, not fixed


def test_a_fixed_condition_draws_nothing_more_from_the_stream():
    """A fixed condition and severity spends no draw on the distribution: its episodes are the
    ones it had before training distributions existed (and its trials keep their ids)."""
    dist = single("motor_failure", 0.1)
    assert not dist.is_mixture and dist.members[0].severity == 0.1
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    assert dist.draw(rng_a, get_preset("paper")) == ("motor_failure", 0.1)
    assert rng_a.random() == rng_b.random()
    ranged = single("wind", {"uniform": [0, 3]})
    assert ranged.members[0].severity == SeverityRange(0.0, 3.0)


def test_a_mixture_trained_grid_parses_expands_and_names_its_trials():
    grid = parse_grid(
        {
            "name": "mix",
            "axes": {
                "algo": ["td3"],
                "obs": ["err3", "err3+wind+failure"],
                "train_condition": [
                    {"mixture": {"nominal": 0.5, "motor_failure": 0.25, "wind": 0.25}},
                    {"wind": {"uniform": [0, 3]}},
                    "motor_failure@0.1",
                ],
            },
        }
    )
    assert len(grid.trials) == 6
    kinds = {(t.obs, t.train_condition, json.dumps(t.train_severity)) for t in grid.trials}
    assert ("err3", "mixture", "null") in kinds and ("err3", "wind", '{"uniform": [0, 3]}') in kinds
    assert all(np.isnan(t.train_severity_value()) for t in grid.trials if t.train_condition == "mixture")


@pytest.mark.parametrize(
    "entry, message",
    [
        (
            {"mixture": {"nominal": 0.5, "wind": -0.5}},
            r"train_condition\[0\]\.mixture\.wind: expected a weight >= 0",
        ),
        (
            {"mixture": {"nominal": 0.5, "rain": 0.5}},
            r"train_condition\[0\]\.mixture\.rain: unknown condition 'rain'",
        ),
        ({"mixture": {"nominal": 0, "wind": 0}}, r"train_condition\[0\]\.mixture: the weights sum to 0"),
        (
            {"wind": {"uniform": [0, 30]}},
            r"train_condition\[0\]\.wind\.uniform\[1\]: 30 is outside \[0, 20\]",
        ),
        ({"motor_failure": {"uniform": [0.5, 0.1]}}, r"motor_failure\.uniform: expected low < high"),
        (
            {"mixture": {"wind": {"weight": 1, "severity": {"uniform": [-1, 2]}}}},
            r"mixture\.wind\.severity\.uniform\[0\]: -1 is outside",
        ),
    ],
)
def test_bad_training_distributions_name_the_field(entry, message):
    with pytest.raises(GridError, match=message):
        parse_grid({"name": "g", "axes": {"algo": ["td3"], "train_condition": [entry]}})


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"obs": "err3+rain"}, r"obs: unknown feature 'rain' in 'err3\+rain'"),
        ({"obs": "err3+wind+wind"}, r"obs: 'err3\+wind\+wind' names a feature twice"),
        (
            {"obs": "err3+gust", "model": "original"},
            r"obs: 'err3\+gust': model 'original' cannot provide 'gust'",
        ),
        (
            {"obs": "err3+paper", "train_condition": "mixture", "train_mixture": {"wind": 1}},
            r"obs: 'err3\+paper': '\+paper' needs a single training condition",
        ),
        ({"obs": "err3+cmd+stack0"}, r"obs: 'err3\+cmd\+stack0': a stack of 0 frames; expected at least 1"),
        (
            {"obs": "err3+stack2+stack3"},
            r"obs: 'err3\+stack2\+stack3' names two frame stacks; expected one stackK",
        ),
        ({"train_condition": "mixture"}, r"train_mixture: expected a mapping"),
        ({"train_query_class": "extreme"}, r"train_query_class: unknown value 'extreme'; expected one of"),
        ({"train_query_class": "medium"}, r"train_query_class: 'medium' shapes multi_axis training queries"),
        ({"train_mixture": {"wind": 1}}, r"train_mixture: given, but train_condition is not 'mixture'"),
    ],
)
def test_bad_observation_sets_and_mixtures_name_the_field(fields, message):
    with pytest.raises(input_errors(), match=message):
        TrialSpec(algo="td3", **fields)


def stack_reference(frames: np.ndarray, k: int) -> np.ndarray:
    """The plain definition: at step t, frames t-k+1 .. t, the episode's first frame standing
    in for those before it; [T, d] -> [T, k d]."""
    idx = np.maximum(np.arange(len(frames))[:, None] - np.arange(k - 1, -1, -1)[None, :], 0)
    return frames[idx].reshape(len(frames), -1)


def _policy(obs: np.ndarray) -> np.ndarray:
    """A deterministic policy that reads the whole stack (so the stack's order matters)."""
    w = np.sin(np.arange(obs.shape[1] * 3)).reshape(obs.shape[1], 3)
    return np.tanh(obs @ w)


def _episode(e, **reset) -> tuple[list[np.ndarray], np.ndarray]:
    """The observations of one episode of ``e`` under :func:`_policy`, and its initial state."""
    obs, _ = e.reset(**reset)
    x0 = e.unwrapped._state[0].copy()
    seen, done = [obs], False
    while not done:
        obs, _, term, trunc, _ = e.step(_policy(obs[None])[0].astype(np.float32))
        seen.append(obs)
        done = term or trunc
    return seen, x0


def test_frame_stack_is_reset_every_episode_and_is_gymnasiums_in_the_env():
    from quadsweep.env.crazyflie_attitude import with_frame_stack

    e = with_frame_stack(CrazyflieAttitudeEnv(obs_set="err3+cmd+stack4", condition="wind"))
    assert e.observation_space.shape == (4 * 6,)
    for seed in (0, 1):  # two episodes: the second starts from its own first frame again
        seen = np.array(_episode(e, seed=seed)[0])
        frames = seen[:, -6:]  # the newest frame is last
        np.testing.assert_array_equal(seen, stack_reference(frames, 4))
        np.testing.assert_array_equal(frames[0, 3:], 0.0)  # no command before the first step


def test_frame_stack_and_commands_are_built_identically_in_the_env_and_the_batch_evaluation():
    from quadsweep.env.crazyflie_attitude import with_frame_stack
    from quadsweep.env.policy import PolicyController
    from quadsweep.env.rollout import sample_disturbances

    obs_set = "err3+wind+cmd+stack3"
    base = CrazyflieAttitudeEnv(obs_set=obs_set, condition="wind", episode_s=4.0)
    e = with_frame_stack(base)
    env_seen, x0 = _episode(e, seed=4, options={"episode": 2})  # the evaluation's episode 2: same wind
    dist = sample_disturbances(4, 3, "wind", "paper", horizon=4.0)
    dist = dist._replace(
        initial_state=dist.initial_state[2:3],
        failure_factor=dist.failure_factor[2:3],
        wind=dist.wind[2:3],
        wind_features=dist.wind_features[2:3],
    )
    np.testing.assert_array_equal(dist.initial_state[0], x0)
    assert dist.wind.any()  # the episode meets a gust: the wind features move
    batch_seen = []

    def recording(o):
        batch_seen.append(o[0].copy())
        return _policy(o)

    q = base._query[:-1][None]
    rollout(PolicyController(recording, obs_set, "wind"), q, "wind", horizon=4.0, disturbances=dist)
    n = min(len(env_seen), len(batch_seen)) - 1
    np.testing.assert_allclose(np.array(batch_seen[:n]), np.array(env_seen[:n]), rtol=1e-5, atol=1e-6)


def test_per_axis_columns_make_up_the_whole_and_saturation_is_measured():
    from quadsweep.pipeline.evaluate import evaluate_once
    from quadsweep.store import schema as S

    nominal = evaluate_once(PIDController("pid2"), 30, "nominal", "paper", seed=2)
    failure = evaluate_once(PIDController("pid2"), 30, "motor_failure", "paper", seed=2)
    for ev in (nominal, failure):
        rows, m = ev.episodes, ev.metrics
        has = rows["n_stable_plateaus"] > 0
        counts = [int(np.sum(has & (rows["axis"] == a))) for a in ("p", "q", "r")]
        for ok in (S.OK_OFFSET, S.OK_OVERSHOOT):  # means over rows: the axes weigh by their rows
            whole = sum(n * m[f"{ok}_{a}"] for n, a in zip(counts, "pqr", strict=True)) / sum(counts)
            assert whole == pytest.approx(m[ok], abs=1e-9)
        assert 0 <= m[S.THRUST_SATURATED] <= 100 and 0 <= m[S.MOTOR1_CAPPED] <= 100
    # healthy motors never reach 65535 here; a capped motor 1 does, at the thrust cap
    assert nominal.metrics[S.MOTOR1_CAPPED] == 0.0
    assert failure.metrics[S.MOTOR1_CAPPED] > 5.0
    assert failure.metrics[S.THRUST_SATURATED] > 5.0


def test_the_stl_reward_is_the_specs_robustness_over_a_recorded_episode():
    """Record an episode of the env trained on reward: stl, then judge the same 0.03 s trace
    offline with the attitude spec: at every plateau start, the minimum of the reward's
    overshoot (offset) margins over the clause's window is the clause's robustness there,
    alpha |step| - overshoot (beta |step| - offset), and the rising margins' maximum is
    the robustness of F[0,T] reached; each step's reward is the documented mean."""
    import math

    from quadsweep.stl.fast import CompiledSpec
    from quadsweep.stl.observers import SPEC_PATH, observer_params
    from quadsweep.stl.parser import load_spec
    from quadsweep.stl.reward import StlReward
    from quadsweep.stl.signals import TraceBatch

    reward = StlReward("published")
    e = CrazyflieAttitudeEnv(query_mode="multi_axis", reward_model=reward, episode_s=3.0)
    obs, _ = e.reset(seed=2)
    rates, rewards = [e._state[0, 7:10].copy()], []
    done = False
    while not done:
        obs, r, term, trunc, _ = e.step(np.tanh(3.0 * obs).astype(np.float32))
        rates.append(e._state[0, 7:10].copy())
        rewards.append(r)
        done = term or trunc
    assert not term
    x = np.array(rates)  # [K + 1, 3]: sample j is the state at 0.03 j
    q = e._query[: len(x)]
    margins = np.array([reward.margins(j, x[j], q[j]) for j in range(len(x))])  # [K+1, axis, clause]
    for j in range(1, len(x)):  # each reward: the mean over axes of the tightest open clause
        want = []
        for a in range(3):
            steps = np.abs(reward._windows[j, a])
            opened = [min(1.0, max(-1.0, m / s)) for m, s in zip(margins[j, a], steps, strict=True) if s]
            want.append(min(opened) if opened else max(-1.0, -abs(x[j, a] - q[j, a]) / math.pi))
        assert rewards[j - 1] == pytest.approx(np.mean(want), abs=1e-12)
    params = observer_params("published")
    spec = load_spec(SPEC_PATH, params)
    terms = CompiledSpec({k: spec.exports[k] for k in ("becomes_stable", "step", "overshoot", "offset")})
    t = 0.03 * np.arange(len(x))
    out = terms.evaluate(TraceBatch(t, {"x": x.T.copy(), "q": q.T.copy()}, {"x": -np.inf, "q": -np.inf}))
    rise = CompiledSpec({"r": spec.exports["rising_ok"]}, robust=True).evaluate(
        TraceBatch(t, {"x": x.T.copy(), "q": q.T.copy()}, {"x": -np.inf, "q": -np.inf})
    )["r"]
    checked = 0
    for a in range(3):
        for j in np.flatnonzero(out["becomes_stable"][a]):
            s = out["step"][a, j]

            # On[a, b] at t0: from the sample in force at t0 + a to the one in force at t0 + b
            def in_force(time):
                return int(np.flatnonzero(t <= time + 1e-9)[-1])

            ovs = list(range(j, in_force(t[j] + params["T1"]) + 1))
            off = list(range(in_force(t[j] + params["T1"]), in_force(t[j] + params["T"]) + 1))
            np.testing.assert_allclose(
                margins[ovs, a, 0].min(), params["alpha"] * abs(s) - out["overshoot"][a, j], atol=1e-12
            )
            np.testing.assert_allclose(
                margins[off, a, 1].min(), params["beta"] * abs(s) - out["offset"][a, j], atol=1e-12
            )
            rising = margins[[i for i in ovs + off], a, 2].max()
            if rise[a, j] > 0 or rising > 0:  # F[0,T] reached: its robustness is the margins' max
                assert (rising > 0) == (rise[a, j] > 0)
            checked += 1
    assert checked >= 6  # a few plateaus on every axis


def test_reward_stl_is_a_trial_field_with_an_id_of_its_own():
    a = TrialSpec(algo="td3")
    b = TrialSpec(algo="td3", reward="stl")
    assert a.trial_id != b.trial_id and "reward" not in json.loads(a.canonical())
    with pytest.raises(input_errors(), match="reward: unknown value 'rtamt'"):
        TrialSpec(algo="td3", reward="rtamt")
    with pytest.raises(input_errors(), match="overshoot_penalty: 2.0 shapes the tracking reward"):
        TrialSpec(algo="td3", reward="stl", overshoot_penalty=2.0)
    from quadsweep.pipeline.train import make_env

    env = make_env(b)
    assert env.reward_model is not None


def test_the_action_rate_penalty_charges_each_change_of_the_commands():
    """reward = max(-1, -(|e|_1 + c |a_t - a_(t-1)|_1) / 3 pi), a_(-1) = 0, against the same
    episode without it."""
    actions = np.array(
        [[0.5, -0.2, 0.1], [0.5, -0.2, 0.1], [-1.0, 2.0, 0.3], [0.0, 0.0, 0.0]], dtype=np.float32
    )

    def run(c):
        e = CrazyflieAttitudeEnv(query_mode="multi_axis", action_rate_penalty=c)
        e.reset(seed=9)
        out = []
        for a in actions:
            _, r, *_ = e.step(a)
            out.append((r, np.abs(e._query[len(out)] - e._state[0, 7:10]).sum()))
        return out

    plain, charged = run(0.0), run(0.25)
    prev = np.zeros(3)
    for (r0, err0), (r1, err1), a in zip(plain, charged, actions, strict=True):
        assert err0 == pytest.approx(err1) and r0 == pytest.approx(max(-1.0, -err0 / (3 * np.pi)))
        change = np.abs(np.clip(a, -1, 1) - prev).sum()
        assert r1 == pytest.approx(max(-1.0, -(err0 + 0.25 * change) / (3 * np.pi)))
        prev = np.clip(a, -1, 1)
    assert TrialSpec(algo="td3", action_rate_penalty=0.1).trial_id != TrialSpec(algo="td3").trial_id
    with pytest.raises(input_errors(), match="action_rate_penalty: expected a weight >= 0, got -1"):
        TrialSpec(algo="td3", action_rate_penalty=-1)


def test_the_relative_overshoot_measure_counts_the_excess_in_shares_of_the_step():
    """overshoot_measure relative: each axis's excess past the target times 0.1 rad/s over the
    step that started its plateau (at least 0.01 rad/s), where absolute counts it in rad/s (the
    env's reward: test_env_rollout_gym); the trial's env measures so; its own trial id; refused
    without a penalty to measure."""
    from quadsweep.pipeline.train import make_env

    query = np.array([[0.2, 0.0, -0.005], [0.2, 0.0, -0.005], [0.25, 0.0, 0.3], [0.25, 0.0, 0.3]])
    relative = overshoot_weights(query, np.zeros(3), OvershootMeasure.RELATIVE)
    later = [2, 0, 0.1 / 0.305]
    np.testing.assert_allclose(relative, [[0.5, 0, -10], [0.5, 0, -10], later, later])
    absolute = overshoot_weights(query, np.zeros(3), OvershootMeasure.ABSOLUTE)
    np.testing.assert_array_equal(absolute, np.sign(plateau_steps(query, np.zeros(3))))

    spec = TrialSpec(algo="td3", query_mode="multi_axis", overshoot_penalty=2.0, overshoot_measure="relative")
    assert make_env(spec).unwrapped.overshoot_measure is OvershootMeasure.RELATIVE  # the trial's env
    recipe = TrialSpec(algo="td3", query_mode="multi_axis", overshoot_penalty=2.0)
    assert spec.trial_id != recipe.trial_id and "overshoot_measure" not in json.loads(recipe.canonical())
    with pytest.raises(input_errors(), match="overshoot_measure: 'relative' measures the overshoot_penalty"):
        TrialSpec(algo="td3", overshoot_measure="relative")
    with pytest.raises(input_errors(), match="overshoot_measure: unknown value 'percent'"):
        TrialSpec(algo="td3", overshoot_penalty=2.0, overshoot_measure="percent")
    with pytest.raises(input_errors(), match="overshoot_measure: unknown value 'percent'"):
        CrazyflieAttitudeEnv(overshoot_penalty=2.0, overshoot_measure="percent")


def test_the_stl_margins_as_a_shaping_term_add_to_the_tracking_reward():
    """stl_reward_weight w: the recipe's reward (tracking with its overshoot shaping) + w x the
    STL reward of the same step, on the same episode; its own trial id; refused beside reward stl."""
    from quadsweep.pipeline.train import make_env
    from quadsweep.stl.reward import StlReward

    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, size=(20, 3)).astype(np.float32)
    recipe = TrialSpec(algo="td3", query_mode="multi_axis", overshoot_penalty=2.0)
    shaped = TrialSpec(algo="td3", query_mode="multi_axis", overshoot_penalty=2.0, stl_reward_weight=0.5)
    a, b = make_env(recipe).unwrapped, make_env(shaped).unwrapped
    a.reset(seed=3)
    b.reset(seed=3)
    stl = StlReward(shaped.eval.stl_preset)
    stl.reset(b._query, 0.03)
    for k, action in enumerate(actions):
        _, r0, done, *_ = a.step(action)
        _, r1, _, *_ = b.step(action)
        if done:
            break
        assert r1 == pytest.approx(r0 + 0.5 * stl(k + 1, b._state[0, 7:10], b._query[k + 1]))
    assert shaped.trial_id != recipe.trial_id and "stl_reward_weight" not in json.loads(recipe.canonical())
    with pytest.raises(input_errors(), match="stl_reward_weight: 1.0 adds the STL margins"):
        TrialSpec(algo="td3", reward="stl", stl_reward_weight=1.0)
    with pytest.raises(input_errors(), match="stl_reward_weight: expected a weight >= 0, got -1"):
        TrialSpec(algo="td3", stl_reward_weight=-1)
