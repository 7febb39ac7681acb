"""The dashboard in a real browser: ``sweep dashboard`` on loopback against a database built
by a tiny sweep, loaded in headless Chromium; the parallel plot must show every row."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest
from conftest import free_port

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

if not Path(CHROMIUM).exists():
    if os.environ.get("CI"):
        raise RuntimeError("CI needs Debian's chromium for the browser test (.ci/run installs it)")
    pytest.skip("no chromium here (apt-get install chromium)", allow_module_level=True)


def test_parallel_plot_shows_every_row(tiny_sweep_db, tmp_path):
    sweep_db = tiny_sweep_db
    from playwright.sync_api import sync_playwright

    con = duckdb.connect(str(sweep_db / "sweep.duckdb"), read_only=True)
    (n_rows,) = con.execute("SELECT count(*) FROM evaluations").fetchall()[0]
    con.close()
    assert n_rows == 2 * 2 + 2 * 2
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "quadsweep", "dashboard", str(sweep_db), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = server.stdout.readline().split()[-1]
        assert url.startswith(f"http://127.0.0.1:{port}/?hip.load_uri=")
        deadline = time.time() + 30
        while time.time() < deadline:  # wait for the server to listen
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        with sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(
                str(tmp_path / "chromium-profile"),
                executable_path=CHROMIUM,
                headless=True,
                args=FLAGS,
                viewport={"width": 1400, "height": 1000},
            )
            try:
                page = ctx.new_page()
                page.goto(url)
                page.wait_for_function("document.body.innerText.includes('Selected:')", timeout=30_000)
                page.wait_for_selector("svg path", timeout=30_000)
                page.screenshot(path=str(tmp_path / "dashboard.png"))
                text = page.inner_text("body")
                lines = page.eval_on_selector_all("svg path.foreground, canvas", "els => els.length")
            finally:
                ctx.close()
        selected = re.search(r"Selected:\s*(\d+)\s*/\s*(\d+)", text)
        assert selected, text[:500]
        assert (int(selected.group(1)), int(selected.group(2))) == (n_rows, n_rows)
        assert lines > 0  # the parallel plot drew its lines
        assert "pid2" in text and "td3" in text  # the table lists the rows
        assert (tmp_path / "dashboard.png").stat().st_size > 20_000
    finally:
        server.terminate()
        server.wait(timeout=10)
