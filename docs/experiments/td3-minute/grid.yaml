# TD3 at grids/paper-fast.yaml's nominal setting (the learning rate falling linearly to 0,
# overshoot_penalty 1.5, one update per 2 env steps: docs/experiments/td3-linear-penalty/grid.yaml, above both
# of the paper's best rows) with its updates made 16 at a time, every 32 env steps, instead of
# 4 every 8: the same updates per env step for a quarter of the training calls, each of
# which costs a fixed dispatch besides its updates (docs/recipes.md, "The algorithms since
# the paper"). Five seeds; `python bench/quality.py --grid docs/experiments/td3-minute/grid.yaml`.
name: td3-minute
axes:
  algo: [td3]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: 240000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 1.5
lr_schedule: linear
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 32, gradient_steps: 16}
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
