"""The experiments' home (``docs/experiments/``): the manifest and the folders one to one, and
every experiment with its note, its figures' record, its command and, where it has one, its
frozen grid; no result file holds a machine's path; every table a page shows is declared once
beside its experiment and rendered somewhere."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from bench import render

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "docs" / "experiments"
ENTRIES = [e for group in yaml.safe_load((EXPERIMENTS / "manifest.yaml").read_text()).values() for e in group]
FOLDERS = sorted(p.name for p in EXPERIMENTS.iterdir() if p.is_dir())
DATE = re.compile(r"\b20\d\d-\d\d-\d\d\b")
# a folder of this machine or another: a scratch or home directory, a venv's absolute path
MACHINE_PATH = re.compile(r"(?<![\w.])/(?:tmp|work|home|root|Users|var/folders|scratch)/")


def test_the_manifest_and_the_folders_are_one_to_one():
    names = [e["name"] for e in ENTRIES]
    assert len(names) == len(set(names)), "an experiment is listed twice"
    assert sorted(names) == FOLDERS


@pytest.mark.parametrize("entry", ENTRIES, ids=lambda e: e["name"])
def test_an_experiment_has_its_note_its_record_and_its_command(entry):
    folder = EXPERIMENTS / entry["name"]
    note = (folder / "note.md").read_text()
    assert note.startswith("# "), "a note opens with its title"
    assert DATE.search(note.split("\n\n")[1]), "a note's opening paragraph dates the run"
    result = folder / "result.json"
    if result.exists():
        record = json.loads(result.read_text())
        assert record["provenance"] in ("measured", "transcribed")
        assert "record" not in entry and "command" not in entry, "the result file holds the command"
        command = record["command"]
    else:
        assert entry.get("record") == "typed", "without a result file the figures are typed in the note"
        assert entry.get("date") and entry.get("command")
        command = entry["command"]
    grids = re.findall(r"(?:grids|docs/experiments)/[\w./-]+?\.yaml", command)
    assert all((ROOT / g).exists() for g in grids), f"{command} names a grid that is not there"
    if (folder / "grid.yaml").exists():
        own = f"docs/experiments/{entry['name']}/grid.yaml"
        users = [e for e in FOLDERS if own in _command(e)]
        assert users, f"nothing runs {own}"


def _command(name: str) -> str:
    result = EXPERIMENTS / name / "result.json"
    if result.exists():
        return json.loads(result.read_text())["command"]
    return next(e["command"] for e in ENTRIES if e["name"] == name)


def test_no_result_file_holds_a_machine_path():
    found = [
        f"{p.relative_to(ROOT)}: {m.group(0)}"
        for p in sorted(EXPERIMENTS.glob("*/result.json"))
        for m in MACHINE_PATH.finditer(p.read_text())
    ]
    assert found == []


def test_the_machine_path_check_catches_one():
    assert MACHINE_PATH.search('"command": "/work/main/.venv/bin/python -m bench.env"')
    assert not MACHINE_PATH.search('"command": ".venv/bin/python -m bench.quality --out runs/q"')


def test_every_declared_table_is_rendered_on_a_page_and_every_block_is_declared():
    declared = render.tables()
    shown = {m.group("id") for page in render.PAGES for m in render.BLOCK.finditer(page.read_text())}
    assert shown - set(declared) == set(), "a page's block has no table"
    assert set(declared) - shown == set(), "a table no page shows"
    counts = {}
    for page in render.PAGES:
        for m in render.BLOCK.finditer(page.read_text()):
            counts[m.group("id")] = counts.get(m.group("id"), 0) + 1
    twice = {k: n for k, n in counts.items() if n > 1}
    assert twice == {}, "a table is shown twice: its figures, stated twice"


def test_the_index_lists_every_experiment():
    index = (EXPERIMENTS / "index.md").read_text()
    assert all(f"({name}/note.md)" in index for name in FOLDERS)
