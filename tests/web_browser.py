"""The browser tests' shared part (tests/test_web.py, tests/test_web_ui.py): build web/dist into a temporary
folder and drive it once in headless Chromium (web/test/drive.mjs), for the session-scoped fixtures in
tests/conftest.py. Screenshots and the page's raw numbers go to out/web/ (git-ignored)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
WEB = ROOT / "web"
OUT = ROOT / "out" / "web"
SECONDS = 8.0  # [s] each walk


def need_tools() -> tuple[str, str]:
    """(node, chromium), or fail naming what to install."""
    node = shutil.which("node")
    if node is None:
        pytest.fail("the browser test needs Node.js >= 20 (apt-get install -y nodejs npm); `make test` checks it")
    if not (WEB / "node_modules" / "playwright-core").is_dir():
        pytest.fail("web/node_modules is missing: run `make web-deps` (npm ci in web/, from web/package-lock.json)")
    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if not Path(chromium).exists():
        pytest.fail(f"no Chromium at {chromium}: apt-get install -y chromium (as root `make web-deps` does it), "
                    "or set CHROMIUM=/path/to/chromium")
    return node, chromium


def build(out: Path) -> Path:
    node, _ = need_tools()
    p = subprocess.run([node, str(WEB / "build.mjs"), "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, f"web/build.mjs failed:\n{p.stdout}\n{p.stderr}"
    return out


def drive(dist: Path) -> dict:
    """What drive.mjs measured in the browser (its results.json)."""
    node, chromium = need_tools()
    shutil.rmtree(OUT, ignore_errors=True)
    p = subprocess.run([node, str(WEB / "test" / "drive.mjs"), "--dist", str(dist), "--out", str(OUT),
                        "--seconds", str(SECONDS)], cwd=ROOT, capture_output=True, text=True, timeout=900,
                       env={**os.environ, "CHROMIUM": chromium})
    assert p.returncode == 0, f"web/test/drive.mjs failed (rc {p.returncode}):\n{p.stdout}\n{p.stderr[-4000:]}"
    return json.loads((OUT / "results.json").read_text())
