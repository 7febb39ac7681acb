# The levers that took TD3 above both of the paper's best rows (docs/experiments/td3-minute/grid.yaml: the
# learning rate falling linearly to 0, overshoot_penalty 1.5, updates made 16 at a time) on
# CrossQ, TQC and DroQ, each at the budget and update ratio of its earlier recipe
# (docs/experiments/modern-algos-long/grid.yaml's CrossQ, docs/experiments/modern-algos/grid.yaml's TQC and DroQ), critics
# 64x64; 5 seeds. `python bench/quality.py --grid docs/experiments/modern-algos-levers/grid.yaml`;
# docs/recipes.md has the table.
name: modern-algos-levers
axes:
  algo: [crossq, tqc, droq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {crossq: 128000, tqc: 96000, droq: 24000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 1.5
lr_schedule: linear
hyperparams:
  crossq: {critic_layers: [64, 64], train_freq: 16, gradient_steps: 16}
  tqc: {learning_rate: 0.001, train_freq: 16, gradient_steps: 16}
  droq: {learning_rate: 0.001, train_freq: 16, gradient_steps: 64, policy_delay: 4}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
