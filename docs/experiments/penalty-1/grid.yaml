# overshoot_penalty 1 at one update per env step: TD3 at SBX's batch 256 and SAC at
# grids/paper-fast.yaml's batch 128, otherwise the paper-level recipe (grids/paper-level.yaml),
# five seeds. `python bench/quality.py --grid docs/experiments/penalty-1/grid.yaml`; docs/bill.md has the table.
name: penalty-1
axes:
  - algo: [td3, sac]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    overshoot_penalty: [1.0]
    seed: [0, 1, 2, 3, 4]
total_steps: {td3: 240000, sac: 192000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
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
