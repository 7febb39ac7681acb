# CrossQ with critics as narrow as its actor (64x64, SBX gives it 1024x1024): the cheapest
# recipe of grids/modern-algos.yaml's algorithms, measured beside them (docs/recipes.md).
name: modern-algos-fast
axes:
  algo: [crossq]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: 64000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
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
