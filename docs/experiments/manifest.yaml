# The recorded experiments: one entry per folder of docs/experiments/ (tests/test_experiments.py
# holds them one to one), in the order of the generated index (docs/experiments/index.md).
# A folder holds its note (note.md: the title, the date, why it was run, what it measured),
# its result (result.json, written by `python -m bench.record NAME -- COMMAND`: the command,
# commit, date and what ran beside it) and, when it has one of its own, its frozen grid
# (grid.yaml). An experiment without a result file names its command and date here, and
# `record: typed`: its figures were typed into its note from the run.

benchmarks:
  - name: env
  - name: stl
  - name: evaluate
  - name: train
  - name: sweep
  - name: cli
  - name: db
  - name: db-seeds
  - name: study-report
  - name: clean-clone
  - name: test-durations
  - name: resume
  - name: falsify
  - name: verify
  - name: firmware
  - name: quickstart

recipes:
  - name: quality
  - name: td3-linear-penalty
  - name: modern-algos
  - name: modern-algos-fast
  - name: modern-algos-long
  - name: modern-algos-longer
  - name: modern-algos-schedule
  - name: modern-algos-levers
  - name: one-cpu-minute
  - name: tqc-droq-longer
  - name: tqc-droq-longest
  - name: td3-minute
  - name: td3-minute-batch128
  - name: td3-minute-192k
  - name: train-cost
  - name: update-cost

the bill:
  - name: pruning
    command: "python -m bench.pruning --grid corner --steps 90000 --checkpoints 18 --seed 3 --json"
    date: 2026-12-14
    record: typed
  - name: pruning-best-point
    command: "python -m bench.quality --grid docs/experiments/pruning-best-point/grid.yaml [--backend sbx] [--updates 8]"
    date: 2026-12-14
    record: typed
  - name: sbx-step
  - name: cpu-binding
  - name: rate-binding
  - name: study-sample
  - name: study-priced
  - name: utd
  - name: penalty-td3
    command: "python -m bench.quality --grid docs/experiments/penalty-td3/grid.yaml"
    date: 2026-12-20
    record: typed
  - name: penalty-1
    command: "python -m bench.quality --grid docs/experiments/penalty-1/grid.yaml"
    date: 2026-12-20
    record: typed
  - name: lr-linear
    command: "python -m bench.quality --grid docs/experiments/lr-linear/grid.yaml"
    date: 2026-12-20
    record: typed
  - name: lr-ppo
    command: "python -m bench.quality --grid docs/experiments/lr-ppo/grid.yaml"
    date: 2026-12-21
    record: typed

robust:
  - name: robust
  - name: robust-desaturate
  - name: gust-training
    command: "python -m bench.gust_training --json"
    date: 2026-12-17
    record: typed
  - name: rewards
    command: "python -m bench.robust --grid docs/experiments/rewards/grid.yaml --json"
    date: 2026-12-17
    record: typed
  - name: robust-vehicle
  - name: robust-vehicle-desaturate
  - name: robust-vehicle-in-range
  - name: robust-vehicle-medium
  - name: robust-vehicle-command-gain
