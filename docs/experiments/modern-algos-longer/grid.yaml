# docs/experiments/modern-algos-long/grid.yaml's CrossQ trained twice as long again (256k steps, the learning
# rate falling to 0 at the last): from 64k to 128k steps its median's OK offset, the one
# column where it misses the paper's SAC row, rose the most of its columns (docs/recipes.md).
# Five seeds; `python bench/quality.py --grid docs/experiments/modern-algos-longer/grid.yaml`.
name: modern-algos-longer
axes:
  algo: [crossq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: 256000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
lr_schedule: linear
hyperparams:
  crossq: {critic_layers: [64, 64]}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid2]
resources: {workers: 2, cpus_per_trial: 1}
