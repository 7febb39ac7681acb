"""Render the docs' tables of measured figures from the recorded results, so that each figure
is stated once: in its experiment's result file (``docs/experiments/NAME/result.json``,
written by ``bench/record.py``).

A page holds a table as a block, ``<!-- table:ID -->`` ... ``<!-- /table:ID -->``; this
fills each block from the table of the same ID. A table's shape is declared beside its
experiment: ``docs/experiments/NAME/table.py`` (and ``docs/study/table.py``) holds a
``TABLES`` dict of ID to function; the tables that summarise many experiments on one page
are in ``bench/pages.py``; the experiments' index is built here from the manifest.
``make docs`` runs it; ``tests/test_figures.py`` fails when a block is stale.

Usage: ``python -m bench.render [--check]`` (``--check``: exit 1 if a page would change).
"""

from __future__ import annotations

import functools
import importlib.util
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path

import yaml

from bench import pages
from bench.tables import EXPERIMENTS, ROOT, md_table

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCK = re.compile(r"(<!-- table:(?P<id>[\w-]+) -->\n)(?P<body>.*?)(<!-- /table:(?P=id) -->)", re.S)
MANIFEST = EXPERIMENTS / "manifest.yaml"


def manifest() -> dict[str, list[dict]]:
    """The experiments by group, in the manifest's order."""
    return yaml.safe_load(MANIFEST.read_text())


def experiments_table() -> str:
    """``docs/experiments/index.md``: every experiment, its date, how its figures were kept,
    and the command that made them."""
    rows = []
    for group, entries in manifest().items():
        for entry in entries:
            name = entry["name"]
            folder = EXPERIMENTS / name
            title = (folder / "note.md").read_text().splitlines()[0].removeprefix("# ")
            path = folder / "result.json"
            if path.exists():
                r = json.loads(path.read_text())
                date, kept, command = r["recorded"][:10], r["provenance"], r["command"]
            else:
                date, kept, command = str(entry["date"]), entry["record"], entry["command"]
            grid = " ([grid](" + f"{name}/grid.yaml))" if (folder / "grid.yaml").exists() else ""
            rows.append([group, f"[{title}]({name}/note.md){grid}", f"`{name}`", date, kept, f"`{command}`"])
    return md_table(["group", "experiment", "name", "date", "figures", "command"], rows, "").rstrip() + "\n"


def _load(path: Path) -> dict[str, Callable[[], str]]:
    spec = importlib.util.spec_from_file_location(f"tables_{path.parent.name.replace('-', '_')}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.TABLES


@functools.cache  # each table module loaded once; the tables read their results when called
def tables() -> dict[str, Callable[[], str]]:
    """Every table by its ID; an ID declared twice is a bug."""
    found: dict[str, Callable[[], str]] = {"experiments": experiments_table, **pages.TABLES}
    for path in sorted([*EXPERIMENTS.glob("*/table.py"), ROOT / "docs" / "study" / "table.py"]):
        for key, table in _load(path).items():
            if key in found:
                raise ValueError(f"table {key!r} is declared twice ({path.relative_to(ROOT)})")
            found[key] = table
    return found


def render(text: str, declared: dict[str, Callable[[], str]] | None = None) -> str:
    declared = declared or tables()

    def fill(m: re.Match) -> str:
        return m.group(1) + declared[m.group("id")]() + m.group(4)

    return BLOCK.sub(fill, text)


def main() -> None:
    check = "--check" in sys.argv[1:]
    declared, stale = tables(), []
    for page in PAGES:
        text = page.read_text()
        new = render(text, declared)
        if new != text:
            stale.append(page.relative_to(ROOT))
            if not check:
                page.write_text(new)
    if check and stale:
        sys.exit(f"stale tables in {', '.join(map(str, stale))}: run `make docs`")
    for page in stale if not check else []:
        print(f"rendered {page}")


if __name__ == "__main__":
    main()
