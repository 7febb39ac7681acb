# DroQ of docs/experiments/modern-algos/grid.yaml with its learning rate falling linearly to 0, the lever that
# made CrossQ in docs/experiments/modern-algos-long/grid.yaml (docs/recipes.md).
name: modern-algos-schedule
axes:
  algo: [droq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: 24000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
lr_schedule: linear
hyperparams:
  droq: {learning_rate: 0.001, gradient_steps: 4, policy_delay: 4}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
