# The README's `make run`: the cheapest recipe measured at the paper's best rows
# (docs/experiments/td3-minute-batch128/grid.yaml, docs/recipes.md) on TD3, two seeds, both PIDs, on a 2-core laptop in
# a few minutes after the install (bench/quickstart.py measures it, and the admitted network's
# OK columns on fresh test queries). The recipe:
# - SBX (JAX) with 16 gradient updates every 32 steps: one update per 2 env steps, each call
#   of the trainer making 16 of them for one dispatch, at batch 128 (the sbx extra, which
#   `make install` installs);
# - multi-axis training queries, as the evaluation commands them;
# - overshoot_penalty 1.5: going past the target costs 2.5x what falling short does;
# - learning rate 1e-3 falling linearly to 0 at the last step, Gaussian action noise 0.1;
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
overshoot_penalty: 1.5
lr_schedule: linear
hyperparams:
  td3: {learning_rate: 0.001, train_freq: 32, gradient_steps: 16, batch_size: 128}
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
