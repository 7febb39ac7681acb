# TQC and DroQ on half as much again and twice as much (docs/experiments/tqc-droq-longer/grid.yaml): there, with
# the learning rate falling to 0, both passed the paper's SAC row on OK rise and overshoot and
# stayed 0.4-0.5 below its OK offset, a column that rose with each budget (TQC 93.60 on 96k
# steps, 99.06 on 256k; DroQ 95.96 on 24k, 99.15 on 96k). TQC on 384k steps, DroQ on 192k, each
# at its setting there. Five seeds; `python bench/quality.py --grid docs/experiments/tqc-droq-longest/grid.yaml`.
name: tqc-droq-longest
axes:
  algo: [tqc, droq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {tqc: 384000, droq: 192000}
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
