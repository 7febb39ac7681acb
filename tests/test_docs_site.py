"""The docs site's strict build can fail: CI and ``make docs`` build it with flags that let a
warning (a broken link or anchor, a page outside the nav) abort the build, and a copy of the
docs with one anchor broken does abort it."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = Path(sys.executable).with_name("mkdocs")


def build_flags(path: Path) -> list[str]:
    """The flags of the ``mkdocs build`` line of a script or Makefile (``--site-dir`` dropped)."""
    line = next(ln for ln in path.read_text().splitlines() if "mkdocs build" in ln)
    words = shlex.split(line.split("mkdocs build", 1)[1])
    flags = []
    skip = False
    for w in words:
        if skip:
            skip = False
        elif w == "--site-dir":
            skip = True
        else:
            flags.append(w)
    return flags


def build(root: Path, site: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    command = [str(MKDOCS), "build", *build_flags(ROOT / ".ci" / "run"), "--site-dir", str(site)]
    return subprocess.run(command, cwd=root, capture_output=True, text=True, env=env, timeout=300)


def test_ci_and_make_build_the_docs_with_the_same_flags_that_keep_warnings():
    ci, make = build_flags(ROOT / ".ci" / "run"), build_flags(ROOT / "Makefile")
    assert ci == make
    assert "--strict" in ci
    # --quiet raises the log level past WARNING: the strict counter would never see one
    assert not {"--quiet", "-q"} & set(ci)


def test_the_docs_build_strictly_and_a_broken_anchor_fails_the_build(tmp_path):
    done = build(ROOT, tmp_path / "site")
    assert done.returncode == 0, done.stderr[-3000:]
    copy = tmp_path / "copy"
    shutil.copytree(ROOT / "docs", copy / "docs")
    shutil.copy(ROOT / "mkdocs.yml", copy / "mkdocs.yml")
    page = copy / "docs" / "reports.md"
    page.write_text(page.read_text() + "\nSee [the tables](#a-heading-that-is-not-there).\n")
    broken = build(copy, tmp_path / "site2")
    assert broken.returncode != 0
    assert re.search(r"no such anchor.*|anchor '#a-heading-that-is-not-there'", broken.stderr), broken.stderr[
        -2000:
    ]


def nav_pages(nav) -> set[str]:
    if isinstance(nav, str):
        return {nav}
    if isinstance(nav, list):
        return set().union(*(nav_pages(item) for item in nav))
    return set().union(*(nav_pages(v) for v in nav.values()))


def test_the_index_lists_the_pages_the_site_navigates():
    import yaml

    nav = nav_pages(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]) - {"index.md"}
    listed = set(re.findall(r"\]\(([^)#]+\.md)\)", (ROOT / "docs" / "index.md").read_text()))
    assert listed == nav
