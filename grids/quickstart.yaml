# The README's `make run`: about 5-10 minutes on a 2-core laptop. TD3 with Gaussian action
# noise, trained on multi-axis queries (independent plateaus on all three axes, as the
# evaluation commands them), beats PID2 on OK rise and average rising time within 10k-30k
# steps; SAC is slower and swings more between checkpoints.
name: quickstart
axes:
  algo: [td3]
  layers: [[32, 32]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1]
total_steps: 30000
checkpoints: 3
query_mode: multi_axis
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal, motor_failure]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
