"""Every measured figure is stated once, in a recorded result (``docs/experiments/*/result.json``):
the pages' rendered tables are current (``bench/render.py``), and no table of the README or
of ``docs/benchmarks.md`` states a figure that no result file holds."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from bench import record, render, tables

ROOT = Path(__file__).resolve().parent.parent

RESULTS = sorted((ROOT / "docs" / "experiments").glob("*/result.json"))
# the study's brackets, each measured from its out dir (bench/bracket.py --write)
BRACKETS = sorted((ROOT / "docs" / "study").glob("*.bracket.json"))
CHECKED = [ROOT / "README.md", ROOT / "docs" / "benchmarks.md"]
NUMBER = re.compile(r"(?<![\w.\-/])-?\d[\d,]*(?:\.\d+)?(?![\w.]*\d)(?![\w])")
PROVENANCE = ("command", "commit", "recorded", "beside", "provenance", "result")


def numbers(value) -> list[float]:
    """Every number a result holds, in its values (not its keys' names)."""
    if isinstance(value, bool):
        return []
    if isinstance(value, int | float):
        return [float(value)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in numbers(v)]
    return []


def held() -> list[float]:
    return [x for p in (*RESULTS, *BRACKETS) for x in numbers(json.loads(p.read_text())["result"])]


def figures(cell: str) -> list[str]:
    """The figures a table cell states: its numbers outside code spans and links' targets."""
    cell = re.sub(r"`[^`]*`", " ", cell)
    cell = re.sub(r"\]\([^)]*\)", "]", cell)
    cell = re.sub(r"\[[^\]]*\]", " ", cell)  # a link's text names a page, not a figure
    return NUMBER.findall(cell)


def stated_figures(page: Path) -> list[tuple[int, str]]:
    """Each table's figures: the cells of its "measured" column if it has one, else every
    cell after the first (a target is a goal, not a figure); not the header or the rule."""
    out, header = [], None
    for n, line in enumerate(page.read_text().splitlines(), 1):
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = [c.lower() for c in cells]
            continue
        if set("".join(cells)) <= set("-: "):
            continue
        if page.name == "README.md" and header[0] == "page":
            continue  # the table of pages
        wanted = [i for i, h in enumerate(header) if h == "measured"] or range(1, len(cells))
        for i in wanted:
            if i < len(cells) and not cells[i].startswith("source"):
                out += [(n, f) for f in figures(cells[i])]
    return out


def matches(text: str, pool: list[float]) -> bool:
    value = float(text.replace(",", ""))
    decimals = len(text.split(".")[1]) if "." in text else 0
    tolerance = 0.5 * 10.0**-decimals + 1e-9
    # a share may be shown as a percentage
    return any(math.isclose(abs(x), abs(value), abs_tol=tolerance) for v in pool for x in (v, 100 * v))


def test_every_result_file_says_where_it_came_from():
    assert RESULTS
    for path in RESULTS:
        record = json.loads(path.read_text())
        missing = [k for k in PROVENANCE if k not in record]
        assert not missing, f"{path.name}: {missing}"
        assert record["provenance"] in ("measured", "transcribed"), path.name


def test_the_rendered_tables_are_current():
    stale = [p.name for p in render.PAGES if render.render(p.read_text()) != p.read_text()]
    assert stale == [], "run `make docs`"


@pytest.mark.parametrize("page", CHECKED, ids=lambda p: p.name)
def test_every_figure_of_a_table_is_held_by_a_result_file(page):
    pool = held()
    orphans = [(n, f) for n, f in stated_figures(page) if not matches(f, pool)]
    assert orphans == [], f"{page.name}: figures no docs/experiments/*/result.json holds (line, figure)"


def test_the_check_catches_a_figure_no_result_holds():
    pool = held()
    assert not matches("123456.789", pool)
    assert figures("`bench/x.py --json` 3.5 / 4 [page 2](x.md)") == ["3.5", "4"]


def test_the_readme_is_short_and_its_cells_too():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200
    long = [n for n, ln in enumerate(lines, 1) if ln.startswith("|") and max(map(len, ln.split("|"))) > 200]
    assert long == [], f"README table cells over 200 characters on lines {long}"


def test_a_record_is_dirty_for_changed_code_not_for_docs_or_an_earlier_record():
    docs = ["docs/experiments/robust-vehicle/result.json", "docs/recipes.md", "README.md"]
    assert record.changed_sources(docs) == []
    grids = ["docs/experiments/a/result.json", "grids/robust.yaml", "docs/experiments/a/grid.yaml"]
    assert record.changed_sources(grids) == ["grids/robust.yaml", "docs/experiments/a/grid.yaml"]


@pytest.mark.parametrize(
    ("label", "name"),
    [
        (
            "td3 64x64 err3+wind trained wind@0-3 overshoot 2 [9e8b7a]",
            "err3+wind trained under wind drawn per episode from [0, 3]",
        ),
        (
            "td3 128x128 err3+wind trained wind@1.5 overshoot 2 lr linear [0a1b2c]",
            "err3+wind (128x128) trained under wind at 1.5, lr falling to 0",
        ),
        (
            "td3 64x64 err3 overshoot 2 measured relative [df358c]",
            "err3, overshoot measured relative to the step",
        ),
        (
            "td3 64x64 err3+failure trained motor_failure 0.5 + nominal 0.5 overshoot 2 flights 20 [3e6dc3]",
            "err3+failure trained under motor failure 0.5 + nominal 0.5 on 20 s flights",
        ),
    ],
)
def test_a_robust_recipe_is_named_by_what_sets_it_apart(label, name):
    assert tables.recipe_name(label) == name
