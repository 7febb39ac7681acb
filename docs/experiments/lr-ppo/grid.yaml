# PPO's learning rate, constant or falling linearly to 0 (lr_schedule, quadsweep.pipeline.schedules),
# at grids/paper-fast.yaml's PPO setting: the paper-level recipe (grids/paper-level.yaml:
# nominal, err3 64x64, SBX, 640k steps, multi-axis queries, overshoot_penalty 2, lr 3e-4),
# five seeds each. `python bench/quality.py --grid docs/experiments/lr-ppo/grid.yaml`; docs/bill.md has
# the table.
name: lr-ppo
axes:
  - algo: [ppo]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    lr_schedule: [constant, linear]
    seed: [0, 1, 2, 3, 4]
total_steps: {ppo: 640000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  ppo: {learning_rate: 0.0003}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
