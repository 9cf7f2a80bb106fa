"""The shell scripts of scripts/: they run on the GPU machine or around a device call, where a syntax error
costs a device session, so every one must at least parse, and the wheel script must refuse bad input
before it downloads anything."""
import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).parents[1] / "scripts").glob("*.sh"))


def test_there_are_scripts():
    assert {"gpu.sh", "gpu_wheels.sh", "device_slim.sh", "unpack_gpu.sh", "unit.sh"} <= {p.name for p in SCRIPTS}


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_parses(script):
    r = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("menagerie, message", [(None, "PEER=1 needs MENAGERIE"),
                                                ("/nonexistent/menagerie", "go1.xml not found")])
def test_gpu_wheels_peer_needs_a_menagerie(tmp_path, menagerie, message):
    # a copy in a scratch "repo": the script cds to its parent folder and writes .git/info/exclude there
    (tmp_path / "scripts").mkdir()
    (tmp_path / ".git" / "info").mkdir(parents=True)
    shutil.copy(Path(__file__).parents[1] / "scripts" / "gpu_wheels.sh", tmp_path / "scripts")
    env = {"PATH": "/usr/bin:/bin", "PEER": "1", "WHEELS": "nothing-to-download"}
    if menagerie:
        env["MENAGERIE"] = menagerie
    r = subprocess.run(["bash", str(tmp_path / "scripts" / "gpu_wheels.sh")], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode != 0
    assert message in r.stderr
    assert not list(tmp_path.glob(".whl*/*"))  # refused before any download
