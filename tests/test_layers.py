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
    "firmware": {"env", "stl", "store", "pipeline"},
    "cli": {"env", "stl", "store", "pipeline", "sweep", "verify", "dashboards", "firmware"},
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


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Each module of the package -> the package's modules it imports, at the top or inside a
    function (a deferred import that closes a cycle is still a cycle)."""
    names = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in names.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name in names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                subs = {f"{node.module}.{a.name}" for a in node.names} & names.keys()
                found |= subs or ({node.module} & names.keys())
        graph[name] = found - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import cycle of ``graph`` found by a depth-first search (one per back edge)."""
    found, state = [], {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                found.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return found


def test_no_module_imports_itself_through_others():
    # the package's __init__ modules are empty: a parent package never closes a cycle
    graph = {k: {m for m in v if m.count(".") > 1} for k, v in import_graph().items()}
    assert cycles(graph) == []


def test_the_cycle_search_finds_a_cycle_closed_by_a_deferred_import():
    graph = {"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": {"a.x"}}
    assert cycles(graph) == [["a.x", "a.y", "a.z", "a.x"]]
    assert cycles({"a.x": {"a.y"}, "a.y": set()}) == []


MAX_MODULE_LINES = 450  # a module past this does more than one job
MAX_COMMAND_LINES = 50  # a command parses its options and calls the library


def test_no_module_is_over_its_size():
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}


def command_lengths(source: str) -> dict[str, int]:
    """Each top-level function of a CLI module that typer registers (decorated), with its
    length in lines, decorators included."""
    return {
        n.name: n.end_lineno - n.decorator_list[0].lineno + 1
        for n in ast.parse(source).body
        if isinstance(n, ast.FunctionDef) and n.decorator_list
    }


def test_every_cli_command_is_thin():
    long = {
        f"{p.name}:{name}": n
        for p in (PACKAGE / "cli").glob("*.py")
        for name, n in command_lengths(p.read_text()).items()
        if n > MAX_COMMAND_LINES
    }
    assert long == {}


def test_the_length_check_counts_a_command_whole():
    source = "@app.command()\ndef big(\n    x: int = 1,\n) -> None:\n" + "    y = 1\n" * 60
    assert command_lengths(source) == {"big": 64}
