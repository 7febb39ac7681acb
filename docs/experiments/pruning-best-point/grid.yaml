# The best point of bench/pruning.py's grid (TD3 err3 16x16) on its recipe, over four training
# seeds: what bench/quality.py compares the backends on (docs/bill.md, "SBX against SB3"):
#   python bench/quality.py --grid docs/experiments/pruning-best-point/grid.yaml
#   python bench/quality.py --grid docs/experiments/pruning-best-point/grid.yaml --backend sbx
#   python bench/quality.py --grid docs/experiments/pruning-best-point/grid.yaml --backend sbx --updates 8
name: pruning-best-point
axes:
  algo: [td3]
  layers: [[16, 16]]
  obs: [err3]
  seed: [0, 1, 2, 3]
total_steps: 45000
checkpoints: 9
query_mode: multi_axis
overshoot_penalty: 0.0
hyperparams:
  td3: {learning_starts: 1000, batch_size: 256}
action_noise:
  td3: {kind: normal, sigma: 0.1}
eval: {queries: 100}
resources: {workers: 2}
