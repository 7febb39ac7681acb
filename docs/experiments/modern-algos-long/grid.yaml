# CrossQ of docs/experiments/modern-algos-fast/grid.yaml trained twice as long, its learning rate falling
# linearly to 0 (the lever of docs/experiments/lr-linear/grid.yaml): the late checkpoints of the short run
# lost what the early ones had (docs/recipes.md).
name: modern-algos-long
axes:
  algo: [crossq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: 128000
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
