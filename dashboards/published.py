"""The PID rows of the paper's published tables (Bernini et al., tables "PIDs and overall
best networks" and "Robustness"), for ``sweep report --compare-published``.

Columns in the paper's order (:data:`pipelines.schema.METRICS`). All came from the
`original` model, the `published` STL parameters and 100 easy 20 s queries.
"""

from __future__ import annotations

PUBLISHED_PID_ROWS: dict[tuple[str, str], tuple[float, ...]] = {
    ("pid2", "nominal"): (70.52, 0.52, 100.00, 0.41, 20.22, 0.00, 0.48, 25.26, 0.00),
    ("pid1", "nominal"): (7.73, 3.44, 94.88, 0.33, 58.93, 3.91, 0.38, 138.44, 50.56),
    ("pid2", "wind"): (70.32, 0.65, 100.0, 0.41, 20.16, 0.0, 0.48, 24.25, 0.0),
    ("pid1", "wind"): (6.55, 2.97, 94.28, 0.33, 60.23, 4.43, 0.38, 146.00, 57.65),
    ("pid2", "motor_failure"): (58.24, 2.94, 93.98, 0.39, 34.33, 4.66, 0.48, 129.36, 58.46),
    ("pid1", "motor_failure"): (14.50, 3.71, 92.13, 0.30, 64.83, 5.67, 0.40, 166.82, 70.45),
}
