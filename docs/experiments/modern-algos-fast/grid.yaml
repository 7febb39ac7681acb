# The cheap ends of docs/experiments/modern-algos/grid.yaml, measured beside it (docs/recipes.md): CrossQ with
# critics as narrow as its actor (SBX gives it 1024x1024), and TD3 at one update every 4 steps.
name: modern-algos-fast
axes:
  algo: [crossq, td3]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {crossq: 64000, td3: 240000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  crossq: {critic_layers: [64, 64]}
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 2}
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
