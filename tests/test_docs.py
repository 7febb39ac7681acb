"""The docs cannot drift: the generated reference pages are current, every grid key, column
and preset parameter is described, every grid in the README and the docs parses, and every
shell example (a ``$`` line of a ``console`` block) runs, the docs' own grid to the end.

Each page's examples run in a fresh directory, in page order, as a user would type them (a
page's sweeps start Ray runtimes of their own, beside the Ray tests' one), with two
substitutions for time: ``make run`` sweeps a tiny copy of ``grids/quickstart.yaml`` (its
steps, seeds and queries cut; ``RUN_GRID``), and the servers (``sweep dashboard``,
``sweep tensorboard``) get a free port, are checked to answer HTTP, then stopped. The
generated CLI page's usage lines are synopses, not examples, and ``make test`` is this suite.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import yaml
from conftest import free_port

from quadsweep.cli.reference_docs import field_error, stale

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(p for p in DOCS.rglob("*.md") if "reference" not in p.parts)]
SERVERS = ("sweep dashboard", "sweep tensorboard")
BLOCK = re.compile(r"^```(\w*)([^\n]*)\n(.*?)^```", re.S | re.M)


def blocks(page: Path) -> list[tuple[str, str, str]]:
    """(language, the rest of the fence line, body) of every fenced block."""
    return [(m.group(1), m.group(2), m.group(3)) for m in BLOCK.finditer(page.read_text())]


def test_generated_reference_pages_are_current():
    assert stale(DOCS) == [], "run `make docs` and commit docs/reference/"


def test_every_grid_key_is_described_and_its_bad_example_is_refused_by_name():
    from quadsweep.pipeline.spec import EvalSpec, FalsifySpec, NoiseSpec
    from quadsweep.sweep.grid import AXES, TOP, Resources, TuneSpec
    from quadsweep.sweep.grid_field import NO_BAD
    from quadsweep.sweep.grid_fields import FIELDS

    paths = {f.path for f in FIELDS}
    nested = {
        "eval": EvalSpec,
        "eval.falsify": FalsifySpec,
        "action_noise.<algo>": NoiseSpec,
        "resources": Resources,
        "tune": TuneSpec,
    }
    for prefix, cls in nested.items():
        for f in dataclasses.fields(cls):
            assert f"{prefix}.{f.name}" in paths, f"{prefix}.{f.name} has no entry in grid_fields.py"
    assert {f"axes.{a}" for a in AXES} <= paths and set(TOP) <= paths
    for f in FIELDS:
        assert f.description.strip() and f.type.strip(), f.path
        if f.bad is NO_BAD:
            continue
        error = field_error(f.path, f.bad, f.context)
        expected = f.path.replace("<algo>", "td3").replace("<name>", "learning_rate")
        assert error.startswith(expected), (f.path, error)
        assert "\n" not in error


def test_every_column_table_and_preset_parameter_is_described():
    from quadsweep.env.params import PARAM_DOCS, PRESETS
    from quadsweep.store import schema as S

    for table, (columns, _key) in S.TABLES.items():
        assert S.TABLE_DOCS[table].strip()
        for name in columns:
            assert S.DESCRIPTIONS.get(name, "").strip(), f"{table}.{name} has no description"
    preset = next(iter(PRESETS.values()))
    names = [f.name for f in dataclasses.fields(preset.params)]
    names += [f.name for f in dataclasses.fields(preset) if f.name not in ("name", "params")]
    assert all(PARAM_DOCS.get(n, "").strip() for n in names), [n for n in names if n not in PARAM_DOCS]


def test_every_grid_in_the_readme_and_docs_parses():
    from quadsweep.sweep.grid import parse_grid

    grids = [
        (page, yaml.safe_load(body))
        for page in PAGES
        for lang, _, body in blocks(page)
        if lang == "yaml" and re.search(r"^name:", body, re.M) and re.search(r"^axes:", body, re.M)
    ]
    assert len(grids) >= 2  # the README's and the grids page's
    for page, data in grids:
        assert parse_grid(data, str(page)).trials, page


def test_a_documented_bad_key_gets_the_documented_one_line_error():
    text = (DOCS / "grids.md").read_text()
    expected = "axes.algo[0]: unknown algorithm 'sax'; expected one of sac, td3, ddpg, ppo, crossq, tqc, droq"
    assert f"`{expected}`" in text
    assert (
        field_error("axes.algo", ["sax"])
        == "axes.algo[0]: unknown algorithm 'sax'; expected one of sac, td3, ddpg, ppo, crossq, tqc, droq"
    )


def _tiny_quickstart(path: Path) -> Path:
    """grids/quickstart.yaml with its budgets cut: one seed, 2 checkpoints of 500 steps."""
    data = yaml.safe_load((ROOT / "grids" / "quickstart.yaml").read_text())
    data["axes"]["seed"] = data["axes"].get("seed", [0])[:1]
    data["total_steps"], data["checkpoints"] = 1000, 2
    for params in (data.get("hyperparams") or {}).values():
        params["learning_starts"] = 100
    data.setdefault("eval", {})["queries"] = 10
    path.write_text(yaml.safe_dump(data))
    return path


def _serve(command: str, cwd: Path, env: dict) -> None:
    """Start a documented server on a free port, check that it answers HTTP, stop it."""
    port = free_port()
    proc = subprocess.Popen(
        f"{command} --port {port}", shell=True, cwd=cwd, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.time() + 60
        while True:
            assert proc.poll() is None, f"{command} exited: {proc.stdout.read()}"
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as response:
                    assert response.status == 200
                    return
            except OSError:
                assert time.time() < deadline, f"{command} never answered on port {port}"
                time.sleep(0.5)
    finally:
        os.killpg(proc.pid, 15)  # the session it was started in: the server and its children
        proc.wait(timeout=30)


EXAMPLE_PAGES = [p for p in PAGES if any(lang == "console" for lang, _, _ in blocks(p))]


def test_the_pages_with_shell_examples_are_the_expected_ones():
    names = {p.name for p in EXAMPLE_PAGES}
    assert {"README.md", "grids.md", "paper.md"} <= names, names


# The front door runs in `make test`; the other pages' examples (a sweep of nine trials, the
# whole study's dry run) are minutes each: `make test-all` and CI run them.
@pytest.mark.parametrize(
    "page",
    [p if p.name == "README.md" else pytest.param(p, marks=pytest.mark.slow) for p in EXAMPLE_PAGES],
    ids=lambda p: p.name,
)
def test_every_shell_example_of_a_page_runs(page, tmp_path):
    """A page's examples in order, in a fresh directory, with the files its blocks name."""
    venv_bin = str(Path(sys.executable).parent)
    if page.name == "README.md":  # the front door: a fresh shell, whose PATH lacks the venv
        bare = ":".join(p for p in os.environ["PATH"].split(":") if Path(p) != Path(venv_bin))
        env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"} | {"PATH": bare}
        assert shutil.which("sweep", path=bare) is None
        (tmp_path / ".venv").symlink_to(ROOT / ".venv")  # the checkout's, where the README runs
    else:  # the other pages start where the README's set-up left the reader
        env = {**os.environ, "PATH": f"{venv_bin}:{os.environ['PATH']}"}
    (tmp_path / "grids").symlink_to(ROOT / "grids")
    tiny = _tiny_quickstart(tmp_path / "tiny-quickstart.yaml")
    ran = []
    for lang, fence, body in blocks(page):
        title = re.search(r'title="([^"]+)"', fence)
        if title:  # a file the examples use, written as the page shows it
            (tmp_path / title.group(1)).write_text(body)
        if lang != "console":
            continue
        for line in body.splitlines():
            if not line.startswith("$ "):
                continue
            command = line[2:].strip()
            if command == "make test":
                continue
            if command == "make run":
                command = f"make -C {ROOT} run RUN_GRID={tiny} RUN_OUT={tmp_path / 'runs' / 'quickstart'}"
            if command.startswith((". ", "source ")):  # it changes the shell: the next lines see it
                done = subprocess.run(
                    ["bash", "-c", f"{command} && env -0"],
                    cwd=tmp_path,
                    env=env,
                    capture_output=True,
                    text=True,
                )
                assert done.returncode == 0, f"{page.name}: {command}\n{done.stderr[-2000:]}"
                env = dict(item.split("=", 1) for item in done.stdout.split("\0") if "=" in item)
            elif command.startswith(SERVERS):
                _serve(command, tmp_path, env)
            else:
                done = subprocess.run(
                    command, shell=True, cwd=tmp_path, env=env,
                    capture_output=True, text=True, timeout=900,
                )  # fmt: skip
                tail = f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
                assert done.returncode == 0, f"{page.name}: {command}\n{tail}"
            ran.append(shlex.split(command)[:2])
    assert ran
    if page.name == "grids.md":  # the docs' own grid ran to the end: every trial is in the database
        import duckdb

        con = duckdb.connect(str(tmp_path / "runs" / "my-grid" / "sweep.duckdb"), read_only=True)
        try:
            statuses = dict(con.execute("SELECT status, count(*) FROM trials GROUP BY status").fetchall())
        finally:
            con.close()
        assert sum(statuses.values()) == 9 and set(statuses) <= {"completed", "stopped"}, statuses


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
