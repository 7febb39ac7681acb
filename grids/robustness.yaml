# Robustness curves: both PIDs and a TD3 net tested at several severities of each condition
# (quadsweep.env.conditions: motor_failure, the loss of motor 1's maximum PWM; wind, the peak gust
# speed in m/s). `sweep report` draws the three OK columns against severity. About 5 minutes
# on a 2-core laptop.
name: robustness
axes:
  algo: [td3]
  layers: [[32, 32]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0]
total_steps: 30000
checkpoints: 3
query_mode: multi_axis
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions:
    - nominal
    - {motor_failure: [0.0, 0.1, 0.18, 0.19, 0.2, 0.21]}
    - {wind: [0.0, 1.0, 2.0, 3.0, 4.0, 6.0]}
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
