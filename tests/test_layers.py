"""The layers' seams, as docs/architecture.md draws them: every import of every module of
the package (at the top or inside a function) goes down, never up or across; only the
store builds an out dir's paths and reads its files."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "quadsweep"
# package -> the quadsweep packages its modules may import (besides itself and quadsweep.errors)
ALLOWED = {
    "env": set(),
    "stl": set(),
    "store": {"stl"},
    "pipeline": {"env", "stl", "store"},
    "sweep": {"env", "stl", "store", "pipeline"},
    "verify": {"env", "stl", "store", "pipeline"},
    "dashboards": {"env", "stl", "store", "pipeline"},
    "cli": {"env", "stl", "store", "pipeline", "sweep", "verify", "dashboards"},
}


def modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE)


def imported(path: Path) -> set[str]:
    """The quadsweep packages a module imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            parts = name.split(".")
            if parts[0] == "quadsweep" and len(parts) > 1:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_goes_down_the_layers(path):
    layer = path.relative_to(PACKAGE).parts[0]
    wrong = imported(path) - ALLOWED[layer] - {layer, "errors"}
    assert not wrong, f"{path.relative_to(PACKAGE)} imports quadsweep.{', quadsweep.'.join(sorted(wrong))}"


def test_env_and_stl_know_nothing_of_the_rest():
    for layer in ("env", "stl"):
        for path in (PACKAGE / layer).rglob("*.py"):
            assert imported(path) <= {layer}, path


# Building a path of the out dir's layout: ``out / "results"``, ``d / "trial.parquet"``, a glob.
LAYOUT = re.compile(
    r"""(/\s*f?["']|glob\(f?["'][^"']*)(results|trials|traces|checkpoints|spec\.json|sweep\.duckdb"""
    r"""|sweep\.json|trial\.parquet|evaluations|episodes|step_|resume_|replay_buffer)"""
)


def test_only_the_store_builds_an_out_dirs_paths():
    for path in modules():
        if path.relative_to(PACKAGE).parts[0] == "store":
            continue
        hits = [m.group(0) for m in LAYOUT.finditer(path.read_text())]
        assert not hits, f"{path.relative_to(PACKAGE)} builds out-dir paths: {hits}"
