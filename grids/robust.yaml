# Robust training (bench/robust.py runs it): the paper-level TD3 recipe of
# grids/paper-level.yaml trained nominal, under wind and under a mixture of every condition,
# each network judged under nominal, motor failure and wind. What a network observes is its
# own axis (quadsweep.env.observations): err3 alone, or with the air velocity its drag sees (+wind)
# and motor 1's loss (+failure). Two levers, both found by bench/gust_training.py:
# - gamma 0.9 instead of the recipe's 0.99: with gusts the policy cannot see coming, the
#   long-horizon critic does not fit and TD3 learns a bang-bang policy (at 60k steps under
#   wind, chatter 0.53 and OK offset 0.2 at 0.99; 0.082 and 79.4 at 0.9);
# - training under wind at 1.5 m/s, half the 3 m/s it is tested at: gusts at full strength
#   drive the vehicle beyond the commands' authority, and a critic that learns from those
#   episodes learns a worse controller for every other one (60k steps, OK sum under wind
#   265 against 220 trained at 3 m/s, and 292 nominal against 265).
# - allocation: desaturate, the vehicle's mixer giving a capped motor 1's share of the moment
#   to the other three (quadsweep.env.allocation): with it every controller under motor failure does
#   as it does nominal (PID2 234.2 against 192.0 on the plain mixer; docs/recipes.md). No
#   training buys that: a 1 s training episode never brings the altitude loop to its cap, so
#   training "under motor failure" never meets the failure (0.0% of its steps).
# Seeds 0-4 for every recipe (the issue's five).
name: robust
allocation: desaturate
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind]
    train_condition: [wind@1.5]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind+failure]
    train_condition:
      - {mixture: {nominal: 0.5, motor_failure: 0.25, wind: {weight: 0.25, severity: 1.5}}}
    seed: [0, 1, 2, 3, 4]
total_steps: 240000
checkpoints: 16
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8, gamma: 0.9}
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal, motor_failure, wind]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
