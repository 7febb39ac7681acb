# The cheap ends of docs/experiments/modern-algos-fast/grid.yaml with the learning rate falling to 0, the
# lever that made CrossQ in docs/experiments/modern-algos-long/grid.yaml: CrossQ on half that run's steps,
# and TD3 at one update every 4 steps, about a CPU-minute per seed (docs/recipes.md).
name: one-cpu-minute
axes:
  algo: [crossq, td3]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {crossq: 64000, td3: 240000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
lr_schedule: linear
hyperparams:
  crossq: {critic_layers: [64, 64]}
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 2}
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
