# docs/experiments/td3-minute/grid.yaml at half its batch (128 transitions per gradient step, SB3's 256
# before): a gradient step's matrix work is about proportional to its batch, and the
# update is most of a training step's CPU. Five seeds;
# `python bench/quality.py --grid docs/experiments/td3-minute-batch128/grid.yaml`.
name: td3-minute-batch128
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
  td3: {learning_rate: 0.001, train_freq: 32, gradient_steps: 16, batch_size: 128}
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
