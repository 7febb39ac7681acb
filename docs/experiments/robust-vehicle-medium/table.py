"""The tables of the experiment ``robust-vehicle-medium``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import robust_grid_table


def robust_vehicle_medium_table() -> str:
    """The same checkpoints on medium test queries."""
    return robust_grid_table("robust-vehicle-medium")


TABLES = {
    "robust-vehicle-medium": robust_vehicle_medium_table,
}
