# TD3 at the learning rate falling linearly to 0 (lr_schedule: linear), between the two
# overshoot penalties measured (docs/experiments/penalty-td3/grid.yaml; docs/experiments/lr-linear/grid.yaml's TD3 at 1):
# at penalty 1 the linear rate raised TD3's OK rise and offset and lost 1.5 points of OK
# overshoot, which a heavier penalty buys back. grids/paper-fast.yaml's nominal TD3 setting
# (1/2 update per env step, batch 256) on the paper-level recipe (grids/paper-level.yaml:
# err3 64x64, SBX, multi-axis queries), five seeds; the penalty-1 trials are lr-linear.yaml's.
# `python bench/quality.py --grid docs/experiments/td3-linear-penalty/grid.yaml`; docs/bill.md has the table.
name: td3-linear-penalty
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    overshoot_penalty: [1.0, 1.5]
    seed: [0, 1, 2, 3, 4]
total_steps: 240000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
lr_schedule: linear
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 4}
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
