"""The benchmark scripts' own helpers: the Playground peer's jax shim and its menagerie check, train_throughput's overrides."""
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import load_module, scratch_repo

_BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _script(name: str):
    """benchmarks/<name>.py as a module (the folder is not a package)."""
    return load_module(_BENCHMARKS / f"{name}.py")


def _peer():
    return _script("playground_peer")


def test_device_put_replicated_stacks_one_copy_per_device():
    peer = _peer()
    x = {"w": jnp.arange(6.0).reshape(2, 3), "n": jnp.int32(4)}
    devs = jax.local_devices()
    out = peer.device_put_replicated(x, devs)
    assert out["w"].shape == (len(devs), 2, 3) and out["n"].shape == (len(devs),)
    for i in range(len(devs)):
        np.testing.assert_array_equal(np.asarray(out["w"][i]), np.asarray(x["w"]))
    assert int(out["n"][0]) == 4
    # what brax does with it: a pmap over the leading axis
    y = jax.pmap(lambda t: t["w"].sum() + t["n"])(out)
    np.testing.assert_allclose(np.asarray(y), 19.0)


def test_menagerie_check_says_what_is_missing(tmp_path):
    peer = _peer()
    with pytest.raises(ValueError, match="pass --menagerie"):
        peer.check_menagerie(None)
    with pytest.raises(ValueError, match="go1.xml"):
        peer.check_menagerie(tmp_path)
    (tmp_path / "unitree_go1" / "assets").mkdir(parents=True)
    (tmp_path / "unitree_go1" / "go1.xml").write_text("<mujoco/>")
    assert peer.check_menagerie(tmp_path) == tmp_path.resolve()


def _throughput():
    return _script("train_throughput")


def test_train_throughput_overrides():
    """--set reaches the configs of every row and of the walking-check run; a bad one stops the script
    before any GPU time is spent, saying why."""
    env_cfg, cfg = _throughput().configs(4096, 20, ["unroll_length=24", "num_minibatches=8", "push.enabled=false"])
    assert (cfg.num_envs, cfg.num_iterations, cfg.unroll_length, cfg.num_minibatches) == (4096, 20, 24, 8)
    assert env_cfg.push.enabled is False
    with pytest.raises(SystemExit, match="unknown config fields"):
        _throughput().configs(4096, 20, ["unrol_length=24"])
    with pytest.raises(SystemExit, match="FIELD=VALUE"):
        _throughput().configs(4096, 20, ["unroll_length"])


def test_walk_row_stops_at_the_first_passing_check(tmp_path):
    """The walking-check row trains once and stops at the first check that passes; training time and
    check time are kept apart; a run that never passes says so with the steps it had."""
    import functools

    from test_ppo import ReachEnv
    from vs_paper.config import TrainConfig
    from vs_paper.training.trainer import train

    tt = _throughput()
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=40, num_minibatches=2, hidden=8, n_blocks=1,
                      checkpoint_every=10**9)
    errors = iter([0.3, 0.2, 0.04, 0.01])
    calls = []

    def fake_check(mode, params, base_config=None):
        calls.append(mode)
        e = next(errors)
        return {"vel_error": e, "fell": False, "passes": e <= 0.05}

    r = tt.walk_row(functools.partial(train, env=ReachEnv()), fake_check, None, cfg, check_every=5)
    assert r["passed"] and r["env_steps"] == 15 * cfg.steps_per_iteration
    assert r["errors"] == [0.3, 0.2, 0.04] and calls == ["PLS"] * 3
    assert r["train_s"] > 0 and r["check_s"] >= 0

    never = tt.walk_row(functools.partial(train, env=ReachEnv()),
                        lambda *a, **k: {"vel_error": 0.01, "fell": True, "passes": False}, None, cfg, check_every=10)
    assert not never["passed"] and never["env_steps"] == 40 * cfg.steps_per_iteration and len(never["errors"]) == 4


def test_train_throughput_refuses_a_bad_walk_variant_before_training():
    with pytest.raises(SystemExit, match="unknown config fields"):
        _throughput().main(["--walk-variant", "unroll_length=24 num_minibatchs=8"])


def _sample_efficiency():
    return _script("sample_efficiency")


def test_sample_efficiency_reads_a_policy_as_committed(tmp_path, monkeypatch):
    """REV:DIR brings back the policy files exactly as committed at REV, not as they are now; a bad
    folder or revision is an error naming it; the targets are 2 × the paper's error + 0.01 m/s."""
    se = _sample_efficiency()
    repo = tmp_path / "repo"
    (repo / "pol").mkdir(parents=True)
    names = ("params.npz", "env_config.json", "train_config.json", "meta.json")
    for n in names:
        (repo / "pol" / n).write_bytes(f"old {n}".encode())
    scratch_repo(repo)
    (repo / "pol" / "params.npz").write_bytes(b"new")
    monkeypatch.chdir(repo)
    out, rev = se.materialize("HEAD:pol", tmp_path / "out")
    assert rev == "HEAD" and {p.name for p in out.iterdir()} == set(names)
    assert (out / "params.npz").read_bytes() == b"old params.npz"
    assert se.materialize("pol", tmp_path / "out2") == (Path("pol"), "working tree")
    with pytest.raises(SystemExit, match="git show HEAD:nope/params.npz"):
        se.materialize("HEAD:nope", tmp_path / "out3")
    with pytest.raises(SystemExit, match="no such policy folder"):
        se.materialize("nope", tmp_path / "out4")
    np.testing.assert_allclose(se.targets("PLS"), (0.0364, 0.03896, 0.0482))
    with pytest.raises(SystemExit, match="no tracking error"):
        se.targets("PLS_blind")


def _fake_menagerie(folder):
    """A menagerie-like unitree_go2 folder from our own MJCF: scene_mjx.xml (floor) including go2_mjx.xml
    (our robot without its floor and push motors, plus a mesh geom whose .obj file does not exist)."""
    import re

    from vs_paper import go2

    xml = go2.MODEL_XML.read_text()
    xml = re.sub(r'\s*<geom name="floor"[^>]*/>', "", xml)
    xml = re.sub(r'\s*<motor name="f_[xy]"[^>]*/>', "", xml)
    xml = xml.replace("<asset>", '<asset>\n    <mesh name="ghost" file="ghost.obj"/>', 1)
    xml = xml.replace('<body name="trunk" pos="0 0 0.32">',
                      '<body name="trunk" pos="0 0 0.32">\n      <geom type="mesh" mesh="ghost" contype="0" conaffinity="0"/>', 1)
    folder.mkdir(parents=True)
    (folder / "go2_mjx.xml").write_text(xml)
    (folder / "scene_mjx.xml").write_text('<mujoco><include file="go2_mjx.xml"/><worldbody>'
                                          '<geom name="floor" type="plane" size="0 0 0.05"/></worldbody></mujoco>')
    return folder


def test_menagerie_go2_loads_without_meshes_and_maps_states(tmp_path):
    import mujoco

    mg = _script("menagerie_go2")
    with pytest.raises(SystemExit, match="scene_mjx.xml not found"):
        mg.check_folder(tmp_path)
    folder = _fake_menagerie(tmp_path / "unitree_go2")
    m = mg.load(folder)  # the mesh file is missing: it must not be read
    assert m.nmesh == 0 and not (m.geom_type == mujoco.mjtGeom.mjGEOM_MESH).any()
    feet = mg.load(folder, feet_only=True)
    collide = {mujoco.mj_id2name(feet, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(feet.ngeom)
               if feet.geom_contype[g] or feet.geom_conaffinity[g]}
    assert collide == {"floor", *mg.FOOT_GEOMS}
    opts = mg.solver_options(m)
    assert opts["iterations"] == 6 and set(opts) == set(mg.SOLVER_FIELDS)
    assert mg.with_options(m, {"iterations": 1}).opt.iterations == 1 and m.opt.iterations == 6
    from vs_paper import go2

    ours = go2.load_model()
    rng = np.random.default_rng(0)
    qpos = np.tile(go2.DEFAULT_QPOS, (3, 1)) + rng.normal(0, 0.1, (3, ours.nq)).astype(np.float32)
    qvel = rng.normal(0, 1, (3, ours.nv)).astype(np.float32)
    q, v, c = mg.map_state(ours, m, qpos, qvel)
    for name in go2.JOINT_NAMES:  # the same joint gets the same value, wherever each model keeps it
        j_o, j_m = (mujoco.mj_name2id(x, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_joint") for x in (ours, m))
        np.testing.assert_array_equal(q[:, m.jnt_qposadr[j_m]], qpos[:, ours.jnt_qposadr[j_o]])
        np.testing.assert_array_equal(v[:, m.jnt_dofadr[j_m]], qvel[:, ours.jnt_dofadr[j_o]])
    np.testing.assert_array_equal(q[:, :7], qpos[:, :7])
    np.testing.assert_array_equal(c, q[:, m.jnt_qposadr[m.actuator_trnid[:, 0]]])  # servos hold the pose


def test_env_profile_runs_tiny(tmp_path, capsys):
    """The GPU profile's variants table end to end on 4 envs: our model with batched DR fields and the
    (fake) menagerie model with feet-only contacts on our states; `bash scripts/gpu.sh profile` runs all
    of it at 4,096 envs (the other tables are the code they were before)."""
    folder = _fake_menagerie(tmp_path / "unitree_go2")
    prof = _script("env_profile")
    with pytest.raises(SystemExit, match="need --menagerie-go2"):
        prof.main(["--variants", "menagerie"])
    prof.main(["--num-envs", "4", "--warm-steps", "0", "--repeats", "1", "--settle", "1", "--tables", "variants",
               "--menagerie-go2", str(folder), "--variants", "mjcf-dr", "menagerie-feet"])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ours") or line.startswith("| menagerie")]
    assert len(rows) == 2 and not any("failed" in r for r in rows), out
    assert "| batched (DR) |" in rows[0] and "| shared |" in rows[1]
    assert rows[1].split("|")[5].strip() == "16"  # 4 foot contacts x 4 pyramid rows: only the feet collide


def test_robot_latency_joins_a_tick_to_its_state_and_command_by_value():
    """benchmarks/robot_latency.py: a tick's state is found among robot_sim's LowStates and its targets among
    the LowCmd frames by exact float32 value; the first frame of a command counts, stand-up ticks do not."""
    join = _script("robot_latency").join
    q = [np.full(12, v, np.float32) for v in (0.1, 0.2, 0.3)]
    sim = {"pub_q": np.array(q), "pub_wall": np.array([10.000, 10.005, 10.010]), "pub_t": np.array([0.0, 0.0185, 0.038]),
           "cmd_q": np.array([q[1] + 1, q[1] + 1, q[2] + 1, q[0] + 1]),
           "cmd_written": np.array([10.007, 10.009, 10.027, 10.030])}
    ctl = {"phase": np.array([0, 1, 1]), "q": np.array(q, float), "q_des": np.array(q, float) + 1,
           "t": np.array([0.0, 0.02, 0.04]), "start": np.array([0.0, 0.021, 0.0405]),
           "seen": np.array([0.0, 0.0195, 0.039]), "sent": np.array([0.001, 0.0215, 0.0415])}
    out = join(sim, ctl)
    np.testing.assert_allclose(out["end to end (LowState written -> LowCmd written)"], [0.002, 0.017])
    np.testing.assert_allclose(out["tick jitter (start - schedule)"], [0.001, 0.0005])
    np.testing.assert_allclose(out["in the loop (state first read -> command written)"], [0.002, 0.0025])
    np.testing.assert_allclose(out["tick interval at the robot"], [0.020])
    np.testing.assert_allclose(out["LowCmd interval (all frames)"], [0.002, 0.018, 0.003])
    # phase: a policy tick's start minus robot_sim's last LowState write before it
    np.testing.assert_allclose(out["phase (tick start - last LowState written)"], [0.021 - 0.0185, 0.0405 - 0.038])


def test_compile_profile_records_each_tests_compiles(tmp_path):
    """benchmarks/pytest_compile_profile.py as a plugin of a pytest run: a test that compiles two programs
    shows them, one that compiles nothing shows none; the summary names both."""
    import json
    import os
    import subprocess
    import sys

    (tmp_path / "test_two.py").write_text(
        "import jax\n\n"
        "def test_compiles():\n"
        "    assert int(jax.jit(lambda x: x + 1)(1)) == 2 and int(jax.jit(lambda x: x * 3)(2)) == 6\n\n"
        "def test_nothing():\n"
        "    assert True\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(_BENCHMARKS.parent), str(_BENCHMARKS)]),
           "COMPILE_PROFILE_DIR": str(tmp_path / "prof"), "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "pytest_compile_profile", "-p", "no:cacheprovider",
                        str(tmp_path / "test_two.py")], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {row["test"].split("::")[1]: row for row in json.loads((tmp_path / "prof" / "rows_main.json").read_text())}
    assert rows["test_compiles"]["counts"].get("/jax/core/compile/backend_compile_duration", 0) >= 2
    assert rows["test_nothing"]["counts"] == {}
    prof = _script("pytest_compile_profile")
    text = prof.summary(tmp_path / "prof")
    assert text.startswith("2 tests") and "test_two.py::test_compiles" in text
    prof.main([str(tmp_path / "prof"), "--write-durations", str(tmp_path / "durations.json")])
    durations = json.loads((tmp_path / "durations.json").read_text())
    assert list(durations) == ["test_two.py"]
    assert durations["test_two.py"] == pytest.approx(sum(row["wall"] for row in rows.values()), abs=0.1)
    with pytest.raises(SystemExit, match="no rows_"):
        prof.main([str(tmp_path), "--write-durations", str(tmp_path / "d.json")])
    assert not (tmp_path / "d.json").exists()


def test_durations_name_every_test_module():
    """tests/durations.json (the order pytest-xdist hands the modules out in) names each test module that
    exists, and every one but the robot's DDS tests (run alone, after the others)."""
    import json
    from pathlib import Path

    here = Path(__file__).parent
    durations = json.loads((here / "durations.json").read_text())
    modules = {p.name for p in here.glob("test_*.py")}
    assert not set(durations) - modules, "modules gone: measure again (benchmarks/pytest_compile_profile.py)"
    assert not modules - set(durations) - {"test_robot_dds.py"}, (
        "modules not measured yet: run the profile and --write-durations (benchmarks/pytest_compile_profile.py)")
    assert all(s >= 0 for s in durations.values())
