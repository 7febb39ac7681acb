# The paper's whole study (grids/paper.yaml: its algorithms, its 20 architectures, its
# observation sets and training conditions) at a fraction of its bill: the recipe's budgets
# per algorithm, SBX with updates batched every 8 steps (TD3: 32), fewer updates or smaller batches
# where they keep the paper's level, the measured overshoot penalties and learning-rate
# schedules, ASHA (grace 1, reduction 4, 16 checkpoints) in one bracket per algorithm and
# training condition. Each choice, what it trades, and where it was measured: docs/bill.md
# ("The whole study, sampled", "The update-to-data trade-off" and the runs after it).
name: paper-fast
axes:
  - algo: [sac]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [1.0]   # measured better than 2 for SAC and TD3 (docs/experiments/penalty-*/grid.yaml)
    lr_schedule: [linear]      # measured better than constant for SAC (docs/experiments/lr-linear/grid.yaml)
    seed: [0]
  - algo: [td3]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [1.5]   # with the falling rate (docs/experiments/td3-linear-penalty/grid.yaml)
    lr_schedule: [linear]
    seed: [0]
  - algo: [ddpg]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [2.0]   # the recipe's; 1 not measured for DDPG
    seed: [0]
  - algo: [ppo]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [2.0]   # the recipe's; 1 not measured for PPO
    lr_schedule: [linear]      # measured better than constant for PPO (docs/experiments/lr-ppo/grid.yaml)
    seed: [0]
  - algo: [sac, ddpg]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3+paper]
    train_condition: [motor_failure, wind]
    overshoot_penalty: [2.0]
    seed: [0]
total_steps: {td3: 240000, ddpg: 240000, sac: 192000, ppo: 640000}
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 32, gradient_steps: 16}  # 16 updates every 32 steps (docs/experiments/td3-minute/grid.yaml)
  ddpg: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
  sac: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8, batch_size: 128}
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
tune: {scheduler: asha, grace_period: 1, reduction_factor: 4, seed: 0, brackets: [algo, train_condition]}
resources: {cpus_per_trial: 1}
