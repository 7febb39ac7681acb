# Learned attitude controllers at the paper's level for the median seed, in under 10 minutes
# of one core per seed (bench/quality.py runs it and prints the median, min and max over the
# five seeds on fresh test queries). The recipe, against the paper's protocol
# (grids/paper-protocol.yaml):
# - SBX (JAX) instead of SB3 on torch, with 8 gradient updates every 8 steps: the same
#   updates per step, 3-5x the steps per second;
# - multi-axis training queries (every axis an independent evaluation-style query) instead
#   of one axis at a time;
# - overshoot_penalty 2: going past the target on the current plateau's step costs 3x what
#   falling short of it does (quadsweep/env/reward.py), which is what the STL overshoot bound asks;
# - learning rate 1e-3 and Gaussian action noise 0.1 for TD3 and DDPG (SB3's OU 0.5 for
#   DDPG explores too wildly for a 0.03 s rate loop);
# - err3 and 64x64, gamma 0.99, otherwise SBX's defaults; 16 checkpoints, each judged on the
#   validation queries (eval seed 0), nominal, under motor failure and under wind.
# The second block trains the TD3 recipe under motor failure and under wind at the default
# severities, for the report's trained_under_* tables (three seeds: the benchmark's budget).
name: paper-level
axes:
  - algo: [td3, ddpg, sac, ppo]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+paper]   # the paper's layouts: the failure factor; the wind and raw u, v, w
    train_condition: [motor_failure, wind]
    seed: [0, 1, 2]
total_steps: {td3: 240000, ddpg: 240000, sac: 192000, ppo: 640000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  ddpg: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  sac: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  ppo: {learning_rate: 0.0003}
action_noise:
  td3: {kind: normal, sigma: 0.1}
  ddpg: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal, motor_failure, wind]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
