# The algorithms since the paper (CrossQ, TQC, DroQ) beside TD3's and SAC's recipes, on the
# quickstart's env and reward, 5 seeds; docs/recipes.md has the measured table
# (bench/quality.py --grid docs/experiments/modern-algos/grid.yaml) and bench/update_cost.py reads the
# networks and batch of each recipe from here.
name: modern-algos
axes:
  algo: [crossq, tqc, droq, td3, sac]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {crossq: 64000, tqc: 96000, droq: 24000, td3: 240000, sac: 192000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  crossq: {critic_layers: [256, 256]}
  tqc: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  droq: {learning_rate: 0.001, gradient_steps: 4, policy_delay: 4}
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  sac: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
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
