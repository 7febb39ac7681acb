# The paper's training protocol on the quality benchmark's budget (bench/quality.py --grid
# grids/paper-protocol.yaml), to set beside grids/paper-level.yaml on the same seeds: the
# model preset's single-axis training queries, SB3 on torch with its default
# hyperparameters, gamma 0.99, the paper's three observation sets. Steps per algorithm are
# what SB3 trains in at most 10 minutes of one core here with two trials at once (SAC ~120,
# TD3 ~200, DDPG ~170, PPO ~700 steps/s). bench/quality.py --grid grids/paper-protocol.yaml --algo td3 --algo sac
# runs the paper's two most-studied algorithms only.
name: paper-protocol
axes:
  algo: [sac, td3, ddpg, ppo]
  layers: [[64, 64]]
  obs: [err3, rates_err6, rates_err_thrust7]
  train_condition: [nominal]
  seed: [0, 1, 2, 3, 4]
total_steps: {sac: 70000, td3: 120000, ddpg: 100000, ppo: 400000}
checkpoints: 10
model: paper
backend: sb3
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
