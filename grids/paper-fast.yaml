# The paper's whole study (grids/paper.yaml: its algorithms, its 20 architectures, its
# observation sets and training conditions) at a fraction of its bill. What each choice
# trades, and where it was measured:
# - the recipe's budgets (grids/paper-level.yaml, bench/quality.py: each algorithm's median
#   seed at the paper's best level on 64x64) instead of 3M steps: 12-21x fewer steps. A
#   narrower or shallower network may need more; ASHA stops the ones that lag.
# - SBX with updates batched every 8 steps (docs/bill.md, "SBX against SB3"): 3-5x the
#   steps/s of SB3's one update per step.
# - updates per env step, from bench/utd.py (docs/bill.md, "The update-to-data trade-off";
#   5 seeds, test queries, against the recipe's target 97 / 98 / 96): TD3 at 1/2
#   (gradient_steps 4 of 8), the cheapest that keeps the target, 0.68 of the training CPU
#   of 1 update per step for 2.9 OK-sum points (1/4 misses OK offset by 0.01). SAC keeps 1:
#   at 1/2 it misses OK offset (96.89). DDPG keeps 1, unmeasured: at 1 it already misses
#   the target's OK offset by 0.4.
# - the batch, from the same benchmark's batch axis (docs/bill.md, "The batch axis"): SAC at
#   128, which keeps the target (97.47 / 98.34 / 99.00) at 0.86 of batch 256's training CPU
#   in one run; at 64 it misses it (rise 96.66, offset 97.63). TD3 keeps SBX's 256: batch
#   128 keeps the target too, at 0.76 of 256 in its run, but half the updates cost 0.68 in
#   theirs; the two together were not measured. The first bracketed sample ran SAC at
#   256 and penalty 2.
# - multi-axis queries, lr 1e-3, Gaussian noise 0.1: the recipe.
# - overshoot_penalty 1 for the nominal SAC trials, 1.5 for TD3's, 2 (the recipe's) for the rest
#   (docs/bill.md, "The overshoot penalty"; grids/penalty-td3.yaml, grids/penalty-1.yaml):
#   TD3 at 1/2 update per step reaches a median OK sum of 297.6 at 1 against 295.0 at 2;
#   SAC's medians rise on every column (98.66 / 99.36 / 99.31 against 97.47 / 98.34 /
#   99.00) for the same median OK sum. DDPG, PPO and the robust trials are not measured at 1.
# - lr_schedule linear (the rate falls from 1e-3 to 0 at the last step) for the nominal SAC
#   trials (docs/bill.md, "The learning-rate schedule"; grids/lr-linear.yaml): SAC's median
#   OK sum 298.4 against 295.3 at a constant rate, its weakest seed above that median. TD3
#   at penalty 1 traded 1.5 points of OK overshoot for rise and offset (297.1 against 297.6);
#   at penalty 1.5 with the falling rate (grids/td3-linear-penalty.yaml) it keeps them and
#   gets the overshoot back: median 99.19 / 99.71 / 99.14, OK sum 297.9 [296.7, 298.3], so the
#   nominal TD3 trials train at linear and 1.5. PPO too (its rate falls from 3e-4;
#   grids/lr-ppo.yaml, docs/bill.md, "The learning-rate schedule"): median OK sum 296.7
#   against 295.0, every column up. DDPG and the robust trials are not measured with it.
# - ASHA, grace 1 and reduction 4 over 16 checkpoints (bench/pruning.py chose them on its
#   corner of the grid): the dry run expects the learned trials at about 0.24 of their
#   checkpoints (quadsweep.sweep.estimate, per bracket); the stopped trials keep their evaluated
#   checkpoints.
# - brackets [algo, train_condition]: an ASHA per algorithm and training condition. One ASHA
#   over all of them (the first sampled run, docs/bill.md) compared SAC and DDPG at the same
#   checkpoint with TD3 and PPO, which learn faster early, and stopped nearly all of them at
#   the first rung: the study could no longer compare algorithms. Brackets let more through
#   (the bracketed sample of this grid, docs/bill.md: 7.59 CPU-hours [5.45, 9.84] projected
#   for the whole grid with the population correction, 14.82 raw; the dry run priced it at
#   8.48 before the run; its best, TD3 32x32x32 err3, 99.13 / 99.72 / 99.60 on test queries,
#   at or above both of the paper's best rows).
# - 16 checkpoints instead of 30: each is evaluated under three conditions, and ASHA's rungs
#   (1, 4) stay where they were.
# - the `paper` model and the paper's layouts (err3+paper) for the failure- and wind-trained
#   trials, as grids/paper.yaml has them.
name: paper-fast
axes:
  - algo: [sac]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [1.0]   # measured better than 2 for SAC and TD3 (grids/penalty-*.yaml)
    lr_schedule: [linear]      # measured better than constant for SAC (grids/lr-linear.yaml)
    seed: [0]
  - algo: [td3]
    depths: [1, 2, 3, 4]
    widths: [4, 8, 16, 32, 64]
    obs: [err3, rates_err6, rates_err_thrust7]
    train_condition: [nominal]
    overshoot_penalty: [1.5]   # with the falling rate (grids/td3-linear-penalty.yaml)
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
    lr_schedule: [linear]      # measured better than constant for PPO (grids/lr-ppo.yaml)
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
  td3: {learning_rate: 0.001, train_freq: 8, gradient_steps: 4}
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
