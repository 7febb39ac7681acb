# CI's smoke sweep: every algorithm on one small net, a couple of thousand steps, both PIDs.
name: smoke
axes:
  algo: [sac, td3, ddpg, ppo]
  layers: [[16, 16]]
  obs: [err3]
  train_condition: [nominal]
  seed: [0]
total_steps: 2000
checkpoints: 2
hyperparams:
  sac: {learning_starts: 200}
  td3: {learning_starts: 200}
  ddpg: {learning_starts: 200}
  ppo: {n_steps: 500, batch_size: 100}
eval:
  queries: 100
  query_class: easy
  test_conditions: [nominal]
  stl_preset: published
  eval_seed: 0
baselines: [pid1, pid2]
resources: {workers: 2, cpus_per_trial: 1}
