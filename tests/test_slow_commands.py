"""Issue 45: standing, slow walking and changing commands. The slow-command protocol counting falls, the gate
and the command deadband in deploy.json, the deadband on the robot (a console message) and on the page
(src/deploy.js, run by node), and the training option's sampler (zero commands and small ones zeroed)."""
import json
import shutil
import subprocess
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import copy_policy

from vs_paper import checkpoint, deploy, evaluate, export, observation, ppo
from vs_paper.env import EnvConfig, eval_config, make_env, zero_commands

ROOT = Path(__file__).resolve().parent.parent


# ---- the protocol ------------------------------------------------------------------------------------------
def _falls_when_sent_forward():
    """A PLS actor that stands at a zero command and crumples (every joint target at -1) once vx > 0: the
    command's vx passes through one hidden unit to every target output."""
    p = ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)
    a = jax.tree.map(jnp.zeros_like, p["actor"])
    vx = observation.slices(16)["command"].start
    a["inp"]["w"] = a["inp"]["w"].at[vx, 0].set(10.0)
    a["out"]["w"] = a["out"]["w"].at[0, :12].set(-5.0)
    return {**p, "actor": a}


@pytest.fixture(scope="module")
def forward_faller():
    return evaluate.slow_commands("PLS", _falls_when_sent_forward(), segment_s=1.0)


def test_the_protocol_counts_falls_and_when_the_command_changed(forward_faller):
    rows = {r["name"]: r for r in forward_faller}
    assert len(rows) == len(evaluate.slow_schedules()) == 1 + 7 * 8 + 4 + 6
    assert not rows["stand"]["fell"] and np.isnan(rows["stand"]["fall_time_s"])
    assert not any(r["fell"] for r in forward_faller if r["kind"] == "turn" or "sideways" in r["name"])
    assert not rows["walk 0.3 m/s at 90 deg"]["fell"]  # vx = 0 exactly: sideways
    assert rows["walk 0.05 m/s at 0 deg"]["fell"] and rows["walk 0.05 m/s at 0 deg"]["fall_time_s"] < 1.0
    # changes: the fall comes in the segment (1 s each here) where vx first turns positive, with its command
    for name, seg, cmd in (("0.5-0 m/s forward", 0, 0.5), ("0-0.1-0.2-0.3-0.1 m/s forward", 1, 0.1),
                           ("0-0.5 m/s forward", 3, 0.5)):
        r = rows[name]
        assert r["fell"] and seg <= r["fall_time_s"] < seg + 1, r
        assert r["fall_command"] == [cmd, 0.0, 0.0]
    s = evaluate.slow_summary(forward_faller)
    assert s["falls"] == sum(r["fell"] for r in forward_faller) and not s["passes"] and not s["standing_fell"]
    assert s["falls_by_kind"]["stand"] == 0 and s["falls_by_kind"]["change"] == 3
    assert s["safe_speed_mps"] is None and s["safe_yaw_rate"] == 0.1  # it fell at 0.5 m/s: no band


def test_the_safe_band_is_the_slowest_speed_above_every_fall():
    runs = [{"kind": "walk", "speed_mps": v, "yaw_rate": 0.0, "fell": v in (0.1, 0.15), "name": f"walk {v}"}
            for v in evaluate.SLOW_SPEEDS]
    runs += [{"kind": "turn", "speed_mps": 0.0, "yaw_rate": w, "fell": w == -0.1, "name": f"turn {w}"}
             for w in (0.1, -0.1, 0.3, -0.3)]
    s = evaluate.slow_summary(runs)
    assert (s["safe_speed_mps"], s["safe_yaw_rate"], s["falls"]) == (0.2, 0.3, 3)


# ---- the gate and the deadband in deploy.json ----------------------------------------------------------------
def _slow(passes=True, speed=0.05, yaw=0.1):
    fell = [] if passes else ["walk 0.1 m/s at 0 deg"]
    return {"mode": "PLS", "engine": "c", "runs": 69, "falls": len(fell), "fell": fell, "passes": passes,
            "standing_fell": False, "safe_speed_mps": speed, "safe_yaw_rate": yaw,
            "runs_by_kind": {}, "falls_by_kind": {}}


def test_deploy_json_carries_the_gate_and_the_band(tmp_path, monkeypatch):
    d = copy_policy(tmp_path)
    checkpoint.write_slow_check(d, _slow(passes=False, speed=0.15))
    cfg = export.export_policy(d, tmp_path / "fails", walking_check="require")
    assert cfg["hardware_ready"] is False and cfg["slow_check"]["passes"] is False
    assert any("falls under slow commands" in r and "walk 0.1 m/s at 0 deg" in r for r in cfg["hardware_not_ready_because"])
    assert (cfg["command_deadband"]["speed_mps"], cfg["command_deadband"]["yaw_rate"]) == (0.15, 0.1)
    on_disk = deploy.read_deploy_json(tmp_path / "fails")
    assert on_disk["format"] == deploy.FORMAT == "vs_paper.deploy/3" and on_disk["command_deadband"] == cfg["command_deadband"]
    checkpoint.write_slow_check(d, _slow())
    assert export.export_policy(d, tmp_path / "ok", walking_check="require")["hardware_ready"] is True
    # none, or one of other params: not ready and no band; "run" runs the check and keeps it
    (d / "slow_check.json").unlink()
    cfg = export.export_policy(d, tmp_path / "none", walking_check="require")
    assert not cfg["hardware_ready"] and cfg["command_deadband"]["speed_mps"] is None
    assert any("not shown to stand and walk slowly" in r and "slow_check.json missing" in r
               for r in cfg["hardware_not_ready_because"])
    calls = []
    monkeypatch.setattr(evaluate, "slow_check", lambda *a, **k: calls.append(a) or _slow(speed=0.1))
    cfg = export.export_policy(d, tmp_path / "run")
    assert len(calls) == 1 and cfg["hardware_ready"] and cfg["command_deadband"]["speed_mps"] == 0.1
    assert json.loads((d / "slow_check.json").read_text())["params_sha256"] == checkpoint.file_sha256(d / "params.npz")


def test_every_committed_policy_has_a_slow_check_of_its_files_and_the_exports_carry_them():
    dirs = sorted((ROOT / "data" / "policies").glob("*/seed*"))
    assert len(dirs) == 21
    for d in dirs:
        chk, why = checkpoint.read_slow_check(d)
        assert chk is not None, why
    for e in sorted((ROOT / "data" / "export").iterdir()):
        cfg = deploy.read_deploy_json(e)
        chk, _ = checkpoint.read_slow_check(ROOT / "data" / "policies" / e.name / "seed0")
        assert cfg["slow_check"] == chk, e.name
        assert cfg["command_deadband"]["speed_mps"] == chk["safe_speed_mps"]
        assert chk["passes"] or not cfg["hardware_ready"]


# ---- the deadband on the robot and the page ----------------------------------------------------------------
def _band_cfg(speed=0.2, yaw=0.1):
    cfg = deploy.read_deploy_json(ROOT / "data" / "export" / "PLS_blind")
    return {**cfg, "command_deadband": {**cfg["command_deadband"], "speed_mps": speed, "yaw_rate": yaw}}


def test_the_deadband_sends_standing_below_the_band_and_says_why():
    cfg = _band_cfg()
    for cmd, sent in (((0.1, 0.0, 0.0), (0, 0, 0)), ((0.1, 0.1, 0.3), (0, 0, 0.3)), ((0.2, 0.0, 0.05), (0.2, 0, 0)),
                      ((0.5, 0.0, 0.0), (0.5, 0, 0)), ((0.0, 0.0, 0.0), (0, 0, 0))):
        out, why = deploy.apply_deadband(cfg, cmd)
        np.testing.assert_array_equal(out, sent)
        assert (why is None) == (tuple(cmd) == tuple(sent)), (cmd, why)
    _, why = deploy.apply_deadband(cfg, (0.1, 0.0, 0.0))
    assert "walking at 0.10 m/s" in why and "walking from 0.2 m/s" in why and "stands still" in why
    out, why = deploy.apply_deadband(_band_cfg(None, None), (0.05, 0.0, 0.01))  # no band shown safe: as given
    np.testing.assert_array_equal(out, (0.05, 0.0, 0.01))
    assert why is None
    with pytest.raises(ValueError, match="command_deadband.speed_mps is -1"):
        deploy.check_deadband(_band_cfg(-1), "x/deploy.json")


def test_the_robot_stands_below_the_band_and_says_so_once(monkeypatch):
    from test_robot import controller, standup_s

    pol = deploy.DeployedPolicy(ROOT / "data" / "export" / "PLS_blind", threads=1)
    monkeypatch.setattr(pol, "cfg", _band_cfg(0.2))
    ctl, link, clock, said = controller(pol, sticks=(0.0, 0.1, 0.0))  # ly 0.1: a tenth of the vx limit
    vx = 0.1 * pol.cfg["command_limits"]["vx"][1]
    assert ctl.run(seconds=0.5) == 0
    log = {k: np.array(v) for k, v in ctl.log.items()}
    n_up = int(round(standup_s(pol.cfg) / pol.cfg["control_dt"]))
    np.testing.assert_array_equal(log["command"][n_up:], 0.0)  # sent as standing, every tick
    held = [m for m in said if "stands still instead" in m]
    assert len(held) == 1 and f"walking at {vx:.2f} m/s" in held[0] and "command deadband" in " ".join(said)


def test_the_example_loop_stands_below_the_band_and_says_so(capsys):
    from conftest import load_module

    loop = load_module(ROOT / "examples" / "deploy_loop.py")
    band = deploy.read_deploy_json(ROOT / "data" / "export" / "PLS")["command_deadband"]["speed_mps"]
    assert band > 0.1  # PLS seed 0 fell at 0.1 m/s in its slow-command check
    loop.run(ROOT / "data" / "export" / "PLS", seconds=0.1, command=(0.1, 0.0, 0.0))
    assert "walking at 0.10 m/s is slower than the PLS policy" in capsys.readouterr().err


def test_the_page_applies_the_same_deadband():
    node = shutil.which("node")
    if node is None:
        pytest.fail("this test needs Node.js >= 20 (apt-get install -y nodejs); `make test` checks it")
    cfg = _band_cfg(0.15, 0.1)
    rng = np.random.default_rng(0)
    cmds = [[0.1, 0, 0], [0.15, 0, 0], [0, 0, 0], [0, 0.14, 0.09], [0.3, 0, 0.05]]
    cmds += rng.uniform(-0.3, 0.3, (60, 3)).round(3).tolist()
    r = subprocess.run([node, str(ROOT / "web" / "test" / "deadband.mjs")], input=json.dumps({"cfg": cfg, "commands": cmds}),
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    page = json.loads(r.stdout)
    for c, p in zip(cmds, page):
        sent, why = deploy.apply_deadband(cfg, c)
        np.testing.assert_array_equal(p["command"], sent)
        assert (p["held"] is None) == (why is None), (c, p, why)
    assert page[0]["held"].startswith("walking at 0.10 m/s") and "stands still instead" in page[0]["held"]


# ---- make paper: the tables and the report ---------------------------------------------------------------
def test_make_papers_step_writes_the_tables_and_the_report_counts_falls_per_policy_and_family(tmp_path):
    from vs_paper import pipeline, report, tables

    root = tmp_path / "policies"
    for seed in (0, 1):
        shutil.copytree(ROOT / "data" / "policies" / "PLS_blind" / f"seed{seed}", root / "PLS_blind" / f"seed{seed}")
    t = pipeline.slow_commands(root, tmp_path, ["PLS_blind"], segment_s=0.1, workers=1)  # 0.6 s runs: no fall
    assert list(t["seed"]) == [0, 1] and (t["falls"] == 0).all() and (t["runs"] == 67).all()
    runs = tables.read_table("slow_commands_runs", tmp_path / "tables")
    assert len(runs) == 2 * 67 and set(runs["kind"]) == set(evaluate.SLOW_KINDS)
    # one seed's runs as if two of them fell: its row, the family's sums, and the gate record beside them
    t.loc[1, ["falls", "falls_walk", "safe_speed_mps", "passes"]] = [2, 2, 0.2, False]
    tables.write_table(t, "slow_commands", "test", tmp_path / "tables")
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path / "tables", root)
    assert "| PLS_blind/seed0 | 0 / 67 | 0/1 | 0/56 | 0/4 | 0/6 | 0.05 m/s | 0.1 rad/s | pass |" in text
    assert "| PLS_blind/seed1 | 2 / 67 | 0/1 | 2/56 | 0/4 | 0/6 | 0.2 m/s | 0.1 rad/s | pass (differs from this run) |" in text
    assert "| **PLS_blind, 2 seed(s)** | **2 / 134** | 0/2 | 2/112 | 0/8 | 0/12 | 0.2 m/s | 0.1 rad/s | 1 of 2 pass |" in text


# ---- the training option -----------------------------------------------------------------------------------
def test_the_sampler_gives_the_zero_share_and_zeroes_small_commands():
    n = 4000
    keys = jax.random.split(jax.random.PRNGKey(3), n)
    raw = jax.vmap(lambda k: jax.random.uniform(k, (3,), minval=-1.0, maxval=1.0))(keys)
    out = np.asarray(jax.vmap(zero_commands, in_axes=(0, 0, None, None))(raw, keys, 0.1, 0.2))
    raw = np.asarray(raw)
    still = np.all(out == 0, axis=1)
    assert 0.08 < still.mean() < 0.12  # 10 % +- 5 binomial sd at n = 4000
    v = np.linalg.norm(out[:, :2], axis=1)
    assert not np.any((v > 0) & (v < 0.2))  # no slow planar command survives
    slow = np.linalg.norm(raw[:, :2], axis=1) < 0.2
    kept = ~still & slow
    assert kept.sum() > 50 and np.all(out[kept, :2] == 0) and np.all(out[kept, 2] == raw[kept, 2])  # yaw kept
    moving = ~still & ~slow
    np.testing.assert_array_equal(out[moving], raw[moving])  # the rest as drawn
    # off: every command as drawn
    np.testing.assert_array_equal(np.asarray(jax.vmap(zero_commands, in_axes=(0, 0, None, None))(raw, keys, 0.0, 0.0)), raw)


def test_the_env_draws_zero_commands_only_when_asked_and_the_default_draws_stay():
    keys = jax.random.split(jax.random.PRNGKey(0), 400)
    draws = {}
    for name, cfg in (("default", EnvConfig()), ("on", EnvConfig(command_zero_share=0.5, command_zero_below=0.2))):
        env = make_env("P20", cfg)
        draws[name] = np.asarray(jax.jit(jax.vmap(env.reset))(keys).info["command"])
    assert not np.any(np.all(draws["default"] == 0, axis=1))
    still = np.all(draws["on"] == 0, axis=1)
    assert 0.4 < still.mean() < 0.6
    moving = ~still & (np.linalg.norm(draws["default"][:, :2], axis=1) >= 0.2)
    # the option draws its zeros from a key of its own: a command it keeps is the default's draw, to the bit
    np.testing.assert_array_equal(draws["on"][moving], draws["default"][moving])
    # evaluation sets its own commands: the option is off there
    assert eval_config(EnvConfig(command_zero_share=0.5)).command_zero_share == 0.0


@pytest.mark.parametrize("field, value", [("command_zero_share", 1.5), ("command_zero_share", -0.1),
                                          ("command_zero_below", -0.2), ("command_zero_below", float("nan"))])
def test_bad_command_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"EnvConfig.{field}="):
        EnvConfig(**{field: value})


def test_the_driven_retrain_is_one_program_of_pls_and_pls_blind_from_one_command(tmp_path, monkeypatch):
    from vs_paper import jobs, presets

    e, _, _ = presets.configs("driven")
    assert (e.command_zero_share, e.command_zero_below) == (0.1, 0.2)
    assert presets.matching(*presets.configs("driven")) == ["driven"]
    started = {}
    monkeypatch.setattr(jobs, "start_programs", lambda run, programs, commit, budget: started.update(
        programs=programs, budget=budget) or {"pid": 0, "commit": commit, "programs": programs})
    jobs.main(["experiment", str(tmp_path / "run"), "--name", "driven", "--commit", "abc", "--budget", "1380"])
    (prog,) = started["programs"]
    assert prog["name"] == "driven" and started["budget"] == 1380
    assert " ".join(prog["train_args"]).startswith("--preset driven --policies PLS PLS_blind --seeds 0 --iterations 765")
    assert 765 * 4096 * 48 >= 150e6  # env steps each, at the default batch
    gpu = (ROOT / "scripts" / "gpu.sh").read_text()
    assert "experiment|driven)" in gpu and "--name $name" in gpu
