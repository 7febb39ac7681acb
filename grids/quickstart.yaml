# The README's `make run`: the paper-level recipe of grids/paper-level.yaml on TD3, two
# seeds, both PIDs, on a 2-core laptop in about 5 minutes after the install (bench/quickstart.py
# measures it, and the admitted network's OK columns on fresh test queries). The recipe:
# - SBX (JAX) with 8 gradient updates every 8 steps: SB3's updates per step, several times
#   the steps per second (the sbx extra, which `make install` installs);
# - multi-axis training queries, as the evaluation commands them;
# - overshoot_penalty 2: going past the target costs 3x what falling short does;
# - learning rate 1e-3 and Gaussian action noise 0.1;
# - err3 and 64x64, gamma 0.99; 12 checkpoints, each judged on the validation queries
#   (eval seed 0), nominal and under motor failure (the report's robustness table).
name: quickstart
axes:
  algo: [td3]
  layers: [[64, 64]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0, 1]
total_steps: 240000
checkpoints: 12
model: paper
backend: sbx
query_mode: multi_axis
overshoot_penalty: 2.0
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 8}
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
