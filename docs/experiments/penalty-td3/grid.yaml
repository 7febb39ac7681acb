# The overshoot penalty's axis for TD3 at grids/paper-fast.yaml's update setting (1/2 update
# per env step, batch 256): the paper-level recipe (grids/paper-level.yaml: nominal, err3
# 64x64, SBX, 240k steps, multi-axis queries) at overshoot_penalty 1 and 0.5 instead of 2,
# five seeds. `python bench/quality.py --grid docs/experiments/penalty-td3/grid.yaml` judges it (selection on
# the validation queries, figures on fresh test queries); docs/bill.md has the table.
name: td3-penalty
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    overshoot_penalty: [1.0, 0.5]
    seed: [0, 1, 2, 3, 4]
total_steps: {td3: 240000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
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
