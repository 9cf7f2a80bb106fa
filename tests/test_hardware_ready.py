"""Hardware readiness: an export is hardware-ready only on a passing walking check (and slow-command check,
tests/test_slow_commands.py) of its very params."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import copy_policy

from vs_paper import checkpoint, export

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "data" / "policies"


def test_blind_policy_is_ready_only_with_a_passing_check_of_these_params(tmp_path, monkeypatch):
    d = copy_policy(tmp_path)
    assert export.export_policy(d, tmp_path / "ok", walking_check="require")["hardware_ready"] is True
    # no check: not ready, and the export says how to get one
    (d / "walking_check.json").unlink()
    cfg = export.export_policy(d, tmp_path / "none", walking_check="require")
    assert cfg["hardware_ready"] is False and cfg["walking_check"] is None
    assert any("not shown to walk" in r and "walking_check.json missing" in r and "scripts/walking_check.py" in r
               for r in cfg["hardware_not_ready_because"])
    # a passing check of other params (a resumed or copied-over policy) does not count
    chk = json.loads((POLICIES / "PLS_blind" / "seed0" / "walking_check.json").read_text())
    checkpoint.write_json(d / "walking_check.json", {**chk, "params_sha256": "0" * 64})
    cfg = export.export_policy(d, tmp_path / "stale", walking_check="require")
    assert cfg["hardware_ready"] is False
    assert any("is not a check of the params.npz" in r and "sha256 differs" in r for r in cfg["hardware_not_ready_because"])
    # nor one of these params run with another env config
    checkpoint.write_json(d / "walking_check.json", chk)
    env_cfg = json.loads((d / "env_config.json").read_text())
    checkpoint.write_json(d / "env_config.json", {**env_cfg, "episode_length": env_cfg["episode_length"] + 1})
    assert not export.export_policy(d, tmp_path / "env", walking_check="require")["hardware_ready"]


def test_export_runs_the_walking_check_itself_and_an_untrained_policy_is_not_ready(tmp_path, monkeypatch):
    """What an export of a 1-iteration blind policy now does: it runs the check (here a stand-in with the
    result the real check gave such a policy: 0.001 m/s against 0.5), stores it with the sha256 of the
    files, and says not ready."""
    from vs_paper import evaluate

    d = copy_policy(tmp_path)
    (d / "walking_check.json").unlink()
    calls = []
    result = {"mode": "PLS", "vx_mean": 0.001, "vel_error": 0.499, "vx_abs_error": 0.499, "speed_error": 0.49,
              "fell": False, "passes": False}
    monkeypatch.setattr(evaluate, "walking_check", lambda *a, **k: calls.append(a) or dict(result))
    cfg = export.export_policy(d, tmp_path / "exp")
    assert len(calls) == 1 and cfg["hardware_ready"] is False
    assert any("fails the 0.5 m/s walking check" in r and "0.499 m/s" in r for r in cfg["hardware_not_ready_because"])
    stored = json.loads((d / "walking_check.json").read_text())
    assert stored == {**result, **checkpoint.policy_fingerprint(d)} == cfg["walking_check"]
    export.export_policy(d, tmp_path / "again")  # the stored check matches: not run again
    assert len(calls) == 1


def test_every_committed_walking_check_is_of_the_committed_files():
    """The committed checks name the sha256 of the params and env config they checked, and match them."""
    dirs = sorted(POLICIES.glob("*/seed*"))
    assert len(dirs) == 21
    for d in dirs:
        chk, why = checkpoint.read_walking_check(d)
        assert chk is not None, why
        assert chk["passes"], d


def test_walking_check_script_exits_non_zero_on_a_fail_and_has_help(tmp_path, monkeypatch, capsys):
    r = subprocess.run([sys.executable, "scripts/walking_check.py", "--help"], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "usage:" in r.stdout and "Exit status" in r.stdout
    import runpy

    from vs_paper import evaluate

    script = runpy.run_path(str(ROOT / "scripts" / "walking_check.py"))
    with pytest.raises(SystemExit) as e:
        script["main"]([str(tmp_path)])
    assert e.value.code == 2 and "not policy folders" in capsys.readouterr().err
    d = copy_policy(tmp_path)
    slow = json.loads((d / "slow_check.json").read_text())
    for walks, stands, rc in ((False, True, 1), (True, True, 0), (True, False, 1)):
        monkeypatch.setattr(evaluate, "walking_check", lambda *a, passes=walks, **k: {
            "mode": "PLS", "vx_mean": 0.3, "vel_error": 0.2 if not passes else 0.01, "vx_abs_error": 0.2,
            "speed_error": 0.2, "fell": False, "passes": passes})
        monkeypatch.setattr(evaluate, "slow_check", lambda *a, passes=stands, **k: {**slow, "passes": passes})
        assert script["main"]([str(d)]) == rc
        for name in ("walking_check.json", "slow_check.json"):
            assert json.loads((d / name).read_text())["params_sha256"] == checkpoint.file_sha256(d / "params.npz")
        err = capsys.readouterr().err
        assert ("FAIL: 1 check(s) of 1 policies failed" in err) == (rc == 1)
        assert ("(walking)" in err) == (not walks) and ("(slow)" in err) == (not stands)
    monkeypatch.setattr(evaluate, "walking_check", lambda *a, **k: pytest.fail("--only slow ran the walking check"))
    assert script["main"]([str(d), "--only", "slow"]) == 1  # slow_check still the failing stand-in


def test_walking_check_sweep_says_where_a_policy_tracks_from_and_writes_nothing(tmp_path, monkeypatch, capsys):
    import runpy

    from vs_paper import evaluate

    script = runpy.run_path(str(ROOT / "scripts" / "walking_check.py"))
    d = copy_policy(tmp_path)
    before = {f.name: f.read_bytes() for f in d.iterdir()}
    # stands below 0.4, lags at 0.4, tracks from 0.5; the sweep's order does not matter
    vx = {0.2: 0.0, 0.3: 0.31, 0.4: 0.2, 0.5: 0.48, 0.7: 0.69}
    monkeypatch.setattr(evaluate, "walking_check", lambda own, params, speed, base_config: {  # its criterion
        "vx_mean": vx[speed], "fell": False, "passes": abs(vx[speed] - speed) <= evaluate.WALK_TOLERANCE})
    assert script["main"]([str(d), "--sweep", "0.7,0.2,0.5,0.3,0.4"]) == 0
    out = capsys.readouterr().out
    row = next(x for x in out.splitlines() if x.startswith(f"| {d} |"))  # the folder as given: two seed0s differ
    assert row.split("|")[2:-1] == [" 0.00 ", " 0.31 ", " 0.20 ", " 0.48 ", " 0.69 ", " 0.5 "]  # 0.3 tracks, 0.4 not
    assert {f.name: f.read_bytes() for f in d.iterdir()} == before
    vx[0.7] = 0.5  # the fastest lags too: it tracks from nowhere in the sweep
    script["main"]([str(d), "--sweep", "0.5,0.7"])
    assert capsys.readouterr().out.splitlines()[-1].endswith("| — |")
    for bad in ("0,0.5", "fast", ""):
        with pytest.raises(SystemExit) as e:
            script["main"]([str(d), "--sweep", bad])
        assert e.value.code == 2 and "--sweep" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        script["main"]([str(d), "--sweep", "0.5", "--only", "slow"])
