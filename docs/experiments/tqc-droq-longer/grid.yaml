# TQC and DroQ on the lever that took CrossQ to the paper's SAC row (docs/experiments/modern-algos-longer/grid.yaml):
# longer training with the learning rate falling to 0 at the last. TQC at docs/experiments/modern-algos/grid.yaml's
# setting on CrossQ's 256k steps; DroQ at its own on four times its 24k. Their OK offset, the
# column where both miss the SAC row, fell with the schedule at their short budgets
# (docs/experiments/modern-algos-schedule/grid.yaml, docs/experiments/modern-algos-levers/grid.yaml); this asks whether the
# budget lifts it. Five seeds; `python bench/quality.py --grid docs/experiments/tqc-droq-longer/grid.yaml`.
name: tqc-droq-longer
axes:
  algo: [tqc, droq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {tqc: 256000, droq: 96000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
lr_schedule: linear
hyperparams:
  tqc: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  droq: {learning_rate: 0.001, gradient_steps: 4, policy_delay: 4}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
