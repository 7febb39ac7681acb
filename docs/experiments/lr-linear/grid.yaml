# The learning rate falling linearly to 0 (lr_schedule: linear, quadsweep.pipeline.schedules) for
# grids/paper-fast.yaml's nominal TD3 and SAC settings: TD3 at 1/2 update per env step and
# batch 256, SAC at 1 and batch 128, both at overshoot_penalty 1; otherwise the paper-level
# recipe (grids/paper-level.yaml: err3 64x64, SBX, multi-axis queries), five seeds. Their
# constant-rate twins are docs/experiments/penalty-td3/grid.yaml's and docs/experiments/penalty-1/grid.yaml's trials.
# `python bench/quality.py --grid docs/experiments/lr-linear/grid.yaml`; docs/bill.md has the table.
name: lr-linear
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    seed: [0, 1, 2, 3, 4]
  - algo: [sac]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    seed: [0, 1, 2, 3, 4]
total_steps: {td3: 240000, sac: 192000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 1.0
lr_schedule: linear
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 4}
  sac: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8, batch_size: 128}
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
