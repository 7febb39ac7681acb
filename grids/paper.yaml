# The paper's full study, for a cluster (`sweep run grids/paper.yaml --address auto --out
# /shared/...`): 4 algorithms x 20 architectures (1-4 layers of 4-64 units) x 3 observation
# sets trained nominal, plus SAC and DDPG (the paper's failure- and wind-trained algorithms)
# over the 20 architectures on err3 under motor failure and under wind; 3M steps, 30
# checkpoints each, every checkpoint tested nominal, under motor failure and under wind.
# The `original` model reproduces the published setting; use `paper` for ours.
name: paper
axes:
  - algo: [sac, td3, ddpg, ppo]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    seed: [0]
  - algo: [sac, ddpg]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3+paper]             # the paper's layouts: the failure factor; the wind and u, v, w
    train_condition: [motor_failure, wind]
    seed: [0]
total_steps: 3000000
checkpoints: 30
model: original
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal, motor_failure, wind]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {cpus_per_trial: 1}
