"""quadsweep: a batch sweep orchestrator with an experiment database, for reinforcement-learning
attitude controllers of a Crazyflie 2.0 judged by robust Signal Temporal Logic.

| package | owns | may import |
|---|---|---|
| :mod:`quadsweep.env` | physics, disturbances, PIDs, queries, gym env, rollout | numpy, numba, gymnasium |
| :mod:`quadsweep.stl` | the STL language: parser, AST, evaluators, observer specs | numpy, numba, lark |
| :mod:`quadsweep.pipeline` | one trial: train, checkpoint, evaluate, falsify | env, stl, store, SB3/SBX |
| :mod:`quadsweep.store` | the out dir's layout, Parquet rows, the schema, DuckDB | pyarrow, duckdb |
| :mod:`quadsweep.sweep` | grid.yaml, Ray Tune orchestration | the layers below, ray |
| :mod:`quadsweep.dashboards` | report tables and figures, HiPlot | store, pipeline |
| :mod:`quadsweep.cli` | the thin ``sweep`` commands | everything |
"""
