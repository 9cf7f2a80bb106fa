"""The env on MuJoCo C (vs_paper.cphysics) against the env on MJX: the same draws, the same physics to
float rounding over a short horizon, the same push-trial outcomes but for a few chaotic ones."""
import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import load_module

from vs_paper import cphysics, evaluate, go2, hostpins, randomization
from vs_paper.checkpoint import load_policy
from vs_paper.env import EnvConfig, make_env

POLICY = "data/policies/PLS/seed0"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def trained():
    params, env_cfg, _, meta = load_policy(POLICY)
    return meta["mode"], params, env_cfg


def _push_envs(mode, env_cfg):
    push = dataclasses.replace(randomization.PUSH_TEST, force=(50.0, 300.0))
    kw = dict(domain_rand=randomization.PUSH_TEST_DR, push=push, command=(0.3, 0.0, 0.0))
    return evaluate._env_for(mode, env_cfg, "mjx", **kw), evaluate._env_for(mode, env_cfg, "c", **kw)


def test_dr_sets_only_the_fields_the_c_engine_takes():
    """randomization.apply_model_params may change only cphysics.DR_FIELDS: the C engine hands those, and
    nothing else of the per-env model, to MuJoCo."""
    env = make_env("PLS", EnvConfig())
    p = randomization.sample_model_params(jax.random.PRNGKey(3), env.config.domain_rand, env._nominal)
    sys = randomization.apply_model_params(env.sys, p, env.config.domain_rand, env._trunk, env._hips)
    flat0 = dict(jax.tree_util.tree_flatten_with_path(env.sys)[0])
    changed = {jax.tree_util.keystr(k) for k, v in jax.tree_util.tree_flatten_with_path(sys)[0]
               if not np.array_equal(np.asarray(v), np.asarray(flat0[k]))}
    assert changed == {".body_mass", ".geom_friction", ".opt.gravity"}
    assert {f".{f}" for f in cphysics.DR_FIELDS} == changed


def test_c_engine_follows_mjx(trained):
    """Narrow DR (noise, delay, randomized masses and gravity): the same pushes and draws, and over 40
    control steps the same trajectory to float rounding; the derived fields the env reads agree too."""
    mode, params, env_cfg = trained
    mjx_env, c_env = _push_envs(mode, env_cfg)
    assert c_env.env is not mjx_env.env and c_env.env.config == mjx_env.env.config
    states = mjx_env.reset(4, 5)
    out = {}
    for name, e in (("mjx", mjx_env), ("c", c_env)):
        (ps, info, obs, fell), rec = e.run(40, ("qpos", "kp"))(params, states)
        out[name] = ps, info, obs, rec
    (ps_m, info_m, obs_m, rec_m), (ps_c, info_c, obs_c, rec_c) = out["mjx"], out["c"]
    assert np.abs(np.asarray(rec_m["qpos"])[-1] - np.asarray(rec_m["qpos"])[0]).max() > 0.05  # it walked
    np.testing.assert_allclose(np.asarray(rec_c["qpos"]), np.asarray(rec_m["qpos"]), atol=2e-3)
    np.testing.assert_allclose(np.asarray(rec_c["kp"]), np.asarray(rec_m["kp"]), atol=0.5)
    np.testing.assert_array_equal(np.asarray(info_c["push_mag"]), np.asarray(info_m["push_mag"]))
    np.testing.assert_array_equal(np.asarray(info_c["rng"]), np.asarray(info_m["rng"]))
    for f, tol in (("geom_xpos", 2e-3), ("site_xpos", 2e-3), ("subtree_com", 2e-3), ("qvel", 0.1)):
        np.testing.assert_allclose(np.asarray(getattr(ps_c, f)), np.asarray(getattr(ps_m, f)), atol=tol, err_msg=f)
    feet = np.asarray(c_env.env._foot_bodies)
    v_c = jax.vmap(lambda d: c_env.env._kinematics(d)["foot_vel"])(ps_c)
    v_m = jax.vmap(lambda d: mjx_env.env._kinematics(d)["foot_vel"])(ps_m)
    np.testing.assert_allclose(np.asarray(v_c), np.asarray(v_m), atol=0.05)
    np.testing.assert_allclose(np.asarray(ps_c.xpos)[:, feet], np.asarray(ps_m.xpos)[:, feet], atol=2e-3)
    np.testing.assert_allclose(np.asarray(info_c["torque"]), np.asarray(info_m["torque"]), atol=0.5)
    np.testing.assert_allclose(np.asarray(obs_c), np.asarray(obs_m), atol=0.1)


def test_c_engine_batch_layout_does_not_change_a_result(trained):
    """MuJoCo C simulates each env alone: an env's trajectory is the same in a batch of 3 and alone."""
    mode, params, env_cfg = trained
    _, c_env = _push_envs(mode, env_cfg)
    states = c_env.reset(3, 1)
    run = c_env.run(20, ("qpos",))
    _, rec = run(params, states)
    _, one = run(params, jax.tree.map(lambda x: x[1:2], states))
    np.testing.assert_allclose(np.asarray(one["qpos"])[:, 0], np.asarray(rec["qpos"])[:, 1], atol=1e-6)


def test_c_engine_nan_is_a_physics_nan(trained, tmp_path, monkeypatch):
    """A state C cannot integrate ends the episode as MJX's NaN does: terminated, start state, no NaN left;
    MuJoCo is not handed it, so it writes no MUJOCO_LOG.TXT into the working directory."""
    monkeypatch.chdir(tmp_path)
    mode, params, env_cfg = trained
    _, c_env = _push_envs(mode, env_cfg)
    env = c_env.env
    s = jax.tree.map(lambda x: x[0], c_env.reset(1, 0))
    bad = s.pipeline_state.replace(qvel=s.pipeline_state.qvel.at[8].set(jnp.nan))
    out = jax.jit(lambda s: env.step(s, jnp.zeros(env.action_size), c_env.task))(s.replace(pipeline_state=bad))
    assert float(out.metrics["nan"]) == 1.0 and float(out.done) == 1.0
    assert np.isfinite(np.asarray(out.pipeline_state.qpos)).all() and np.isfinite(np.asarray(out.obs["state"])).all()
    assert not list(tmp_path.iterdir())


def test_push_trials_on_both_engines_agree(trained):
    """The same 40 trials (same draws) on MJX and on C: the outcomes agree but for a chaotic few
    (measured on the 2 × 2,000 trials of this policy: 99.85 % with DR, 98.85 % without)."""
    mode, params, env_cfg = trained
    for dr in (True, False):
        got = {e: evaluate.push_trials(mode, params, n_trials=40, batch=20, domain_rand=dr, seed=2, base_config=env_cfg,
                                       engine=e) for e in evaluate.ENGINES}
        np.testing.assert_array_equal(got["c"]["force"], got["mjx"]["force"])
        assert 0 < got["mjx"]["success"].sum() < 40  # both outcomes among the trials
        assert np.sum(got["c"]["success"] != got["mjx"]["success"]) <= 3, dr


def test_c_engine_skips_the_steps_after_a_fall_and_keeps_every_outcome(trained):
    """Within ``restarted_frozen`` (what push_trials runs in) a trial that fell is not simulated after the
    env restarted it: the same trials fall, every trial that stood ends with the same bits, and the fallen
    ones stop where they restarted. Outside it, a restarted env is simulated again (the flag is reset)."""
    mode, params, env_cfg = trained
    _, c_env = _push_envs(mode, env_cfg)
    states = c_env.reset(20, 2 * 100_003)  # the first chunk of push_trials(seed=2) above
    run = c_env.run(250, ())
    c = c_env.env.c_physics
    plain = run(params, states)[0]
    with c.restarted_frozen():
        frozen = run(params, states)[0]
    again = run(params, states)[0]
    fell = np.asarray(plain[3])
    assert 0 < fell.sum() < 20
    np.testing.assert_array_equal(np.asarray(frozen[3]), fell)
    for f in ("time", "qpos", "qvel", "qacc_warmstart"):
        np.testing.assert_array_equal(np.asarray(getattr(frozen[0], f))[~fell], np.asarray(getattr(plain[0], f))[~fell])
        np.testing.assert_array_equal(np.asarray(getattr(again[0], f)), np.asarray(getattr(plain[0], f)))
    t_plain, t_frozen = np.asarray(plain[0].time)[fell], np.asarray(frozen[0].time)[fell]
    assert (t_frozen <= t_plain).all() and (t_frozen < t_plain).any()


def test_first_of_identical_groups_rows_by_their_bytes():
    a = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, 4.0], [1.0, 2.0], [-0.0, 2.0]])  # -0.0 is not 0.0's bytes
    b = np.array([0, 0, 0, 0, 1])
    first, (again, their_first) = cphysics._first_of_identical(np.arange(5), [a, b])
    np.testing.assert_array_equal(first, [0, 2, 4])
    np.testing.assert_array_equal(again, [1, 3])
    np.testing.assert_array_equal(their_first, [0, 0])
    ids, none = cphysics._first_of_identical(np.array([2, 4]), [a, b])  # only the envs asked about
    np.testing.assert_array_equal(ids, [2, 4])
    assert none is None


def test_c_engine_simulates_identical_envs_once_and_keeps_every_bit(trained, monkeypatch):
    """Within ``identical_shared`` (push_trials with DR off) envs that walk the same nominal trajectory until
    their pushes are simulated once: every output keeps its bits, and fewer envs reach MuJoCo C. Outside
    it every env is simulated again (the flag is reset)."""
    from mujoco import batch

    mode, params, env_cfg = trained
    push = dataclasses.replace(randomization.PUSH_TEST, force=(50.0, 300.0))
    c_env = evaluate._env_for(mode, env_cfg, "c", domain_rand=randomization.off(), push=push, command=(0.3, 0.0, 0.0))
    finish = evaluate._walk_then_push(c_env, params, 250)
    states = c_env.reset(24, 5)
    c = c_env.env.c_physics
    stepped = []
    step = batch.Batch.step
    monkeypatch.setattr(batch.Batch, "step", lambda b, ids=None: (stepped.append(b.nsim if ids is None else len(ids)),
                                                                 step(b, ids))[1])
    def run():  # the callbacks have all run when it returns
        return jax.block_until_ready(finish(states))

    plain = run()
    n_plain, stepped[:] = sum(stepped), []
    with c.identical_shared():
        shared = run()
    n_shared, stepped[:] = sum(stepped), []
    again = run()
    assert n_shared < 0.95 * n_plain and sum(stepped) == n_plain
    for got in (shared, again):
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(plain)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_engine_choice_is_checked(monkeypatch):
    monkeypatch.setenv("VS_PAPER_ENGINE", "C")
    with pytest.raises(ValueError, match="VS_PAPER_ENGINE"):
        evaluate.default_engine()
    monkeypatch.setenv("VS_PAPER_ENGINE", "mjx")
    assert evaluate.default_engine() == "mjx"
    monkeypatch.delenv("VS_PAPER_ENGINE")
    assert evaluate.default_engine() == ("c" if jax.default_backend() == "cpu" else "mjx")
    with pytest.raises(ValueError, match="valid choices"):
        evaluate._env_for("PLS", None, "warp")


def test_the_engine_is_a_constructor_argument():
    """make_env(physics="c") is the C engine's env (no patched copy of an MJX env); an unknown engine is
    refused naming the choices."""
    env = make_env("PLS", physics="c")
    assert env.physics == "c" and isinstance(env.c_physics, cphysics.CPhysics)
    assert make_env("PLS").physics == "mjx" and make_env("PLS").c_physics is None
    assert evaluate._env_for("PLS", None, "c").env.physics == "c"
    with pytest.raises(ValueError, match=r"physics='warp'; valid choices: \('mjx', 'c'\)"):
        make_env("PLS", physics="warp")


def test_c_engine_subtree_masses_are_sums_in_body_order(get_env):
    """Each subtree mass is its bodies' masses summed one by one in body order, whatever the batch (a
    matmul's order depends on the BLAS kernel, which OpenBLAS picks by the CPU: the next test)."""
    c = cphysics.CPhysics(get_env("PLS", "eval").mj_model)
    rng = np.random.default_rng(0)
    for n in (1, 3, 24):
        mass = np.asarray(c.model.body_mass) * rng.uniform(0.9, 1.1, (n, c.model.nbody))
        got = c.subtree_mass(mass)
        for b in range(c.model.nbody):
            want = [0.0] * n
            for k in np.flatnonzero(c._subtree[b]):
                want = [w + float(mass[i, k]) for i, w in enumerate(want)]
            np.testing.assert_array_equal(got[:, b], want)


SUBTREE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from vs_paper import go2
    from vs_paper.cphysics import CPhysics
    c = CPhysics(go2.load_model())
    mass = np.asarray(c.model.body_mass) * np.random.default_rng(0).uniform(0.9, 1.1, (200, 3, c.model.nbody))
    mine = np.stack([c.subtree_mass(m) for m in mass]); blas = np.stack([m @ c._subtree.T for m in mass])
    print(json.dumps([mine.tobytes().hex(), blas.tobytes().hex()]))
""")


@pytest.mark.skipif(not hostpins.is_x86_64_v3(), reason="runs OpenBLAS's Haswell kernels (AVX2, FMA)")
def test_c_engine_subtree_masses_do_not_follow_openblas_core_type():
    """OPENBLAS_CORETYPE stands in for the core OpenBLAS detects on another host: its matmul's bits follow
    it (so the stand-in works), the C engine's subtree masses do not."""
    out = {}
    for core in ("Haswell", "Sandybridge"):
        env = dict(os.environ, OPENBLAS_CORETYPE=core)
        res = subprocess.run([sys.executable, "-c", SUBTREE], env=env, cwd=ROOT, capture_output=True, text=True)
        assert res.returncode == 0, res.stderr[-2000:]
        out[core] = json.loads(res.stdout.splitlines()[-1])
    assert out["Haswell"][1] != out["Sandybridge"][1]
    assert out["Haswell"][0] == out["Sandybridge"][0]


def test_c_engine_without_its_idle_geoms_hands_back_the_full_models_bits():
    """The batches step the model without the geoms that never collide (idle_geoms_removed): over 60 control
    steps of walking-like commands, with randomized masses, friction and gravity, every field a control step
    hands back (geom_xpos of every geom of the full model included) has the bits of the full model's."""
    fast, full = cphysics.CPhysics(go2.load_model()), cphysics.CPhysics(go2.load_model(), drop_idle_geoms=False)
    m = full.model
    assert fast._keep is not None and fast._run.ngeom == 5 < m.ngeom == 37 and full._run is m
    assert cphysics.idle_geoms_removed(cphysics.c_model(go2.load_model(contacts="all")))[0].ngeom == 24
    rng = np.random.default_rng(0)
    n = 8
    def f32(x):  # the env hands float32 to the callback
        return np.asarray(x, np.float32)

    state = [f32(np.zeros(n)), f32(np.tile(m.key_qpos[0], (n, 1))), f32(np.zeros((n, m.nv))), f32(np.zeros((n, m.nv)))]
    dr = [f32(m.body_mass * rng.uniform(0.9, 1.1, (n, m.nbody))), f32(rng.uniform(0.4, 1.0, (n, m.ngeom))),
          f32(np.tile(m.opt.gravity, (n, 1)) + rng.normal(0, 0.1, (n, 3)))]
    for step in range(60):
        q_t = f32(m.key_qpos[0][7:] + rng.normal(0, 0.3, (n, 4, 12)))
        cmd = [q_t, f32(np.full((n, 4, 12), 30.0)), f32(np.full((n, 4, 12), 0.8)),
               f32((step == 20) * rng.normal(0, 100, (n, 4, 2))), f32(rng.uniform(0.9, 1.1, n))]
        a, b = fast._host(*state, *cmd, *dr), full._host(*state, *cmd, *dr)
        for name, x, y in zip(("time", "qpos", "qvel", "qacc_warmstart", "ctrl") + cphysics._DERIVED, a, b):
            assert x.shape == y.shape and np.array_equal(x.view(np.uint32), y.view(np.uint32)), (step, name)
        state = list(a[:4])
    assert np.ptp(np.asarray(state[1])[:, 2]) > 0  # the envs went different ways (their DR draws)


def test_c_engine_steps_without_mujocos_timers_and_keeps_every_bit(monkeypatch):
    """A control step runs with MuJoCo's time callback off (``timers_off``: nested uses share the switch, the
    callback is back after the last), and hands back the bits of a step with the callback on."""
    import contextlib

    import mujoco
    from mujoco import batch

    ptr = cphysics._TIME_CALLBACK.pointer()
    assert ptr is not None and ptr.value  # the Python bindings install one
    before = ptr.value
    with cphysics.timers_off():
        with cphysics.timers_off():
            assert ptr.value is None
        assert ptr.value is None
        m = cphysics.c_model(go2.load_model())
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d)
        assert d.timer[mujoco.mjtTimer.mjTIMER_STEP].number == 1 and d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration == 0
    assert ptr.value == before
    mujoco.mj_step(m, d)
    assert d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0  # the callback's clock again

    engine = cphysics.CPhysics(go2.load_model())
    n, m = 6, engine.model
    rng = np.random.default_rng(1)
    def f32(x):
        return np.asarray(x, np.float32)

    seen = []
    step = batch.Batch.step
    monkeypatch.setattr(batch.Batch, "step", lambda b, ids=None: (seen.append(ptr.value), step(b, ids))[1])
    state = [f32(np.zeros(n)), f32(np.tile(m.key_qpos[0], (n, 1))), f32(np.zeros((n, m.nv))), f32(np.zeros((n, m.nv)))]
    dr = [f32(np.tile(m.body_mass, (n, 1))), f32(np.full((n, m.ngeom), 0.8)), f32(np.tile(m.opt.gravity, (n, 1)))]
    cmd = [f32(m.key_qpos[0][7:] + rng.normal(0, 0.3, (n, 4, 12))), f32(np.full((n, 4, 12), 30.0)),
           f32(np.full((n, 4, 12), 0.8)), f32(rng.normal(0, 50, (n, 4, 2))), f32(np.ones(n))]
    off = engine._host(*state, *cmd, *dr)
    assert seen == [None] * 4 and ptr.value == before
    monkeypatch.setattr(cphysics, "timers_off", contextlib.nullcontext)
    on = engine._host(*state, *cmd, *dr)
    assert seen[4:] == [before] * 4
    for x, y in zip(off, on):
        assert np.array_equal(x.view(np.uint32), y.view(np.uint32))


def test_c_midphase_benchmark_prints_both_models_and_checks_the_bits(capsys):
    bench = load_module(ROOT / "benchmarks" / "c_midphase.py")
    assert bench.main(["--steps", "20", "--reps", "2"]) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| engine") or r.startswith("| full")]
    assert [r.split("|")[2].strip() for r in rows] == ["5", "37"]
    assert all(r.rstrip(" |").endswith("yes") for r in rows)  # the midphase picks pairs; it changes no bit
    with pytest.raises(SystemExit):
        bench.main(["--steps", "0"])


def test_c_skip_fallen_benchmark_times_both_arms_and_checks_the_outcomes(capsys):
    bench = load_module(ROOT / "benchmarks" / "c_skip_fallen.py")
    assert bench.main([POLICY, "--trials", "20", "--batch", "20", "--reps", "1"]) == 0
    rows = [r.split("|") for r in capsys.readouterr().out.splitlines() if r.startswith(f"| {POLICY}")]
    assert [r[2].strip() for r in rows] == ["narrow", "off"]
    assert all(r[11].strip() == "yes" and r[12].strip() == "not its trials" for r in rows)  # batch 20: not committed
    assert all(0 < int(r[4]) < 20 and float(r[8]) > 0 for r in rows)  # some fell (steps to skip); C was timed
    assert bench.main([POLICY, "--trials", "20", "--batch", "20", "--reps", "1", "--lever", "share"]) == 0
    out = capsys.readouterr().out
    rows = [r.split("|") for r in out.splitlines() if r.startswith(f"| {POLICY}")]
    assert "CPU-s share" in out and [r[2].strip() for r in rows] == ["off"]  # DR off only: where it is used
    # the saving itself is counted in test_c_engine_simulates_identical_envs_once_and_keeps_every_bit
    assert rows[0][11].strip() == "yes" and float(rows[0][10]) > 0 and float(rows[0][8]) > 0
    with pytest.raises(SystemExit):
        bench.main([POLICY, "--reps", "0"])
    with pytest.raises(SystemExit):
        bench.main(["data/policies/PLS"])
    with pytest.raises(SystemExit):
        bench.main([POLICY, "--lever", "cap"])


DIGEST = "from vs_paper import cphysics, go2; print(cphysics.model_digest(cphysics.c_model(go2.load_model())))"


def test_an_engine_is_called_by_its_models_name_in_every_process():
    """The jitted programs call the engine by a name made of its model's bytes (vs_paper.host_call), so that
    they are the same programs, and cached as such, in every process: envs share one engine per model,
    a second live engine of a model takes another name, another model (or the idle geoms kept) another."""
    m = go2.load_model()
    a = cphysics.CPhysics.shared(m)
    assert cphysics.CPhysics.shared(go2.load_model()) is a and a.host_name == f"vs_paper_cphysics_{a.digest}"
    b = cphysics.CPhysics(m)
    assert b.digest == a.digest and b.host_name != a.host_name
    assert cphysics.CPhysics(m, drop_idle_geoms=False).digest != a.digest
    assert cphysics.CPhysics(go2.load_model(contacts="all")).digest != a.digest
    res = subprocess.run([sys.executable, "-c", DIGEST], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split()[-1] == a.digest
