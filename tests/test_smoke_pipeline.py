"""The whole notebook pipeline, as `make paper` runs it, on smoke sizes (tiny training, a few trials): every
notebook executes and the report and push table come out. Marked ``pipeline``: `make test` runs it (in
the same pytest session as the other tests), `make unit` leaves it out; `make smoke` runs it alone."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.pipeline
def test_every_notebook_runs_on_smoke_sizes():
    log = ROOT / "out" / "smoke.log"
    log.parent.mkdir(exist_ok=True)
    with open(log, "w") as fh:
        # one process per evaluation step: the other tests of this session fill the cores already, and a
        # spawned worker would import and compile everything again (spawned workers: tests/test_custom_mode.py)
        r = subprocess.run(["make", "--no-print-directory", "smoke", f"PY={sys.executable}"], cwd=ROOT, stdout=fh,
                           stderr=subprocess.STDOUT, env={**os.environ, "MAKEFLAGS": "", "VS_PAPER_WORKERS": "1"},
                           timeout=1800)
    tail = log.read_text()[-4000:]
    assert r.returncode == 0, f"make smoke failed (exit {r.returncode}); the end of {log}:\n{tail}"
    assert "smoke pipeline OK" in tail
    assert (ROOT / "out" / "smoke" / "figures" / "vs_paper.md").stat().st_size > 0
