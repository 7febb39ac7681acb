# Robust training on the paper's vehicle (bench/robust.py runs it): grids/robust.yaml's TD3
# recipe with the plain mixer (allocation: mixer), where a capped motor 1 loses its share of
# the moment. Each recipe is trained on fresh 1 s episodes (train_flight_s 0, as
# grids/robust.yaml) and on consecutive 1 s windows of 20 s flights (train_flight_s 20: the
# vehicle, the altitude loop and its thrust cap, motor 1's cap and the gusts carried from one
# episode to the next, so that training visits the states the 20 s evaluation does:
# quadsweep.env.crazyflie_attitude, "Flights"). Fresh episodes never bring the thrust to its
# cap (0.0% of their steps under PID2); flights do as often as evaluation does (about 40%).
# - Failure training is a mixture: half the flights nominal, half under motor 1's default loss
#   (0.2), whose ceiling equals the altitude loop's thrust cap, so the cap binds in those
#   flights as in the evaluation. Trained at 0.2 alone the failure feature never reads "no
#   loss" and the network fails nominal (seed 0, flights: OK sum 190 nominal); a loss drawn
#   from [0, 0.2] meets the cap only above 0.18 (motor 1's headroom above the thrust cap is
#   65,535 (1 - loss) - 52,428 against at most 1,400 PWM of attitude command).
#   err3+failure+thrust also observes the altitude loop's thrust, without which a network
#   cannot know when motor 1 is at its ceiling.
# - train_flight_s 5: flights that end before the thrust cap binds for long (PID2 under
#   failure: at its cap 0.5% of the first 2 s, 8-12% of the next 4, 76% of the last 2).
# - stl_reward_weight: the STL reward's clause margins (reward: stl) added to the recipe's
#   reward as a shaping term, at one weight (0.1), on fresh episodes (the STL reward opens its
#   windows over one episode's query).
# - Twice the budget with the learning rate falling to 0 (total_steps and lr_schedule as axes
#   of their blocks), the levers that took the nominal recipe above the paper's rows
#   (docs/experiments/td3-minute/grid.yaml), for the wind-trained network, the failure-trained one and the
#   mixture of all three, on fresh episodes: they still rose at 240k steps.
# - The STL shaping at two smaller weights (0.01, 0.03), where 0.1 lost to the recipe; and
#   the wind-trained network on gusts drawn per episode from [0, 3] m/s, the test's 3 at
#   their top, against 1.5 fixed.
# - The overshoot shaping measured relative to the plateau's step (overshoot_measure:
#   relative), as the STL overshoot clause judges it: on medium queries the networks fail the
#   clause most on small steps, whose tolerance the absolute measure makes cheap to exceed.
# - The wind-trained network on 480k steps observing its previous command too (err3+wind+cmd),
#   from which a policy can infer what the gust did to it.
# Seeds 0-4 for every recipe (the issue's five).
name: robust-vehicle
allocation: mixer
axes:
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+failure, err3+failure+thrust]
    train_condition: [{mixture: {nominal: 0.5, motor_failure: 0.5}}]
    train_flight_s: [0, 20]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    train_flight_s: [0, 20]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+failure]
    train_condition: [{mixture: {nominal: 0.5, motor_failure: 0.5}}]
    train_flight_s: [5]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    train_flight_s: [5]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind]
    train_condition: [wind@1.5]
    train_flight_s: [0, 20]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind+failure+thrust]
    train_condition:
      - {mixture: {nominal: 0.5, motor_failure: 0.25, wind: {weight: 0.25, severity: 1.5}}}
    train_flight_s: [0, 20]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    stl_reward_weight: [0.1]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind]
    train_condition: [wind@1.5]
    total_steps: [480000]
    lr_schedule: [linear]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+failure]
    train_condition: [{mixture: {nominal: 0.5, motor_failure: 0.5}}]
    total_steps: [480000]
    lr_schedule: [linear]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind+failure+thrust]
    train_condition:
      - {mixture: {nominal: 0.5, motor_failure: 0.25, wind: {weight: 0.25, severity: 1.5}}}
    total_steps: [480000]
    lr_schedule: [linear]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    stl_reward_weight: [0.01, 0.03]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind]
    train_condition: [{wind: {uniform: [0, 3]}}]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind]
    train_condition: [wind@1.0, wind@2.0]
    total_steps: [480000]
    lr_schedule: [linear]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[128, 128]]
    obs: [err3+wind]
    train_condition: [wind@1.5]
    total_steps: [480000]
    lr_schedule: [linear]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3]
    train_condition: [nominal]
    overshoot_measure: [relative]
    seed: [0, 1, 2, 3, 4]
  - algo: [td3]
    layers: [[64, 64]]
    obs: [err3+wind+cmd]
    train_condition: [wind@1.5]
    total_steps: [480000]
    lr_schedule: [linear]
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
