"""The docs site's strict build can fail: CI and ``make docs`` build it with flags that let a
warning (a broken link or anchor, a page outside the nav) abort the build, and a site with
mkdocs.yml's settings and one anchor broken does abort it."""

from __future__ import annotations

import os
import re
import shlex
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


def small_site(root: Path, extra: str = "") -> Path:
    """A two-page copy of the site with mkdocs.yml's own settings (its theme, extensions and
    validation), ``extra`` appended to its second page: what the strict build does with a
    warning, in seconds rather than the whole site's minute (CI builds the whole site too)."""
    import yaml

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    config["nav"] = [{"Home": "index.md"}, {"Reports": "reports.md"}]
    (root / "docs").mkdir(parents=True)
    (root / "docs" / "index.md").write_text("# Home\n\nSee [the reports](reports.md#the-tables).\n")
    (root / "docs" / "reports.md").write_text("# Reports\n\n## The tables\n\nText.\n" + extra)
    (root / "mkdocs.yml").write_text(yaml.safe_dump(config))
    return root


def test_a_broken_anchor_fails_the_strict_build_and_a_sound_site_passes(tmp_path):
    sound = build(small_site(tmp_path / "sound"), tmp_path / "site")
    assert sound.returncode == 0, sound.stderr[-3000:]
    broken_site = small_site(tmp_path / "broken", "\nSee [the tables](#a-heading-that-is-not-there).\n")
    broken = build(broken_site, tmp_path / "site2")
    assert broken.returncode != 0
    assert "a-heading-that-is-not-there" in broken.stderr, broken.stderr[-2000:]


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
