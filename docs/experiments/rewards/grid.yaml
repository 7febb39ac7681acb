# The paper's STL-derived reward against its tracking reward, on the same seeds (issue 21;
# bench/robust.py --grid docs/experiments/rewards/grid.yaml runs it): the paper-level TD3 recipe of
# grids/paper-level.yaml, trained nominal, with
# - the paper's reward, max(-1, -|e|_1 / 3 pi) per step (overshoot_penalty 0);
# - the recipe's shaping of it: going past the target costs 3x (overshoot_penalty 2), the
#   trials of grids/robust.yaml's nominal recipe (the same ids: gamma 0.9 there too);
# - reward: stl, the attitude spec's clause margins at every step (quadsweep.stl.reward).
# Each judged under nominal, motor failure and wind on fresh test queries, on robust.yaml's
# vehicle (allocation: desaturate).
name: rewards
allocation: desaturate
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    reward: [tracking]
    overshoot_penalty: [0.0, 2.0]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    reward: [stl]
    seed: [0, 1, 2, 3, 4]
total_steps: 240000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8, gamma: 0.9}
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal, motor_failure, wind]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
