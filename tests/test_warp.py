"""EnvConfig.physics_impl (MJX's Warp physics, issue 47): validation, the default (JAX) program unchanged, the
Warp buffers and batching rules, the wheel's pieces (scripts/warp.sh) and benchmarks/warp_check.py.

Tests that step Warp itself need warp-lang, which `make venv` does not install: they run where ``import
warp`` works (e.g. ``pip install --target DIR warp-lang==1.18.0`` and DIR on PYTHONPATH), on Warp's CPU
device (``VS_PAPER_WARP_CPU=1``), and are skipped elsewhere."""
import dataclasses
import hashlib
import importlib.util
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import load_module

from vs_paper import go2, randomization, warp_physics
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig, eval_config, make_env

ROOT = Path(__file__).parents[1]
HAS_WARP = importlib.util.find_spec("warp") is not None
needs_warp = pytest.mark.skipif(not HAS_WARP, reason="warp-lang is not installed (not in `make venv`)")


def test_physics_impl_is_a_checked_choice():
    assert EnvConfig().physics_impl == "jax"
    with pytest.raises(ValueError, match=r"EnvConfig.physics_impl='Warp'; valid choices: \['jax', 'warp'\]"):
        EnvConfig(physics_impl="Warp")
    # evaluation steps JAX whatever the policy trained on (a warp policy is evaluated on any machine)
    assert eval_config(EnvConfig(physics_impl="warp")).physics_impl == "jax"


@pytest.mark.skipif(any(d.platform == "gpu" for d in jax.devices()), reason="a CUDA device is visible")
def test_warp_without_cuda_fails_with_one_clear_message(monkeypatch):
    monkeypatch.delenv(warp_physics.CPU_ENV, raising=False)
    with pytest.raises(RuntimeError, match=r"physics_impl='warp' runs MJX's Warp physics on an NVIDIA GPU, and jax "
                                           r"sees no CUDA device here \(platforms \['cpu'\]\)"):
        make_env("PLS", EnvConfig(physics_impl="warp"), worlds=4)


def test_warp_env_arguments_are_checked():
    warp = EnvConfig(physics_impl="warp")
    with pytest.raises(ValueError, match=r"needs make_env\(..., worlds=N\).*got worlds=None"):
        make_env("PLS", warp)
    with pytest.raises(ValueError, match="got worlds=0"):
        make_env("PLS", warp, worlds=0)
    with pytest.raises(ValueError, match="physics='c' has its own"):
        make_env("PLS", warp, physics="c", worlds=4)
    with pytest.raises(ValueError, match="give it only with EnvConfig.physics_impl='warp'"):
        make_env("PLS", EnvConfig(), worlds=4)


@pytest.mark.slow  # two env-step programs traced and compared (make test SLOW=1)
def test_default_env_is_the_jax_program_it_was():
    """physics_impl='jax' (the default): the model and start state are mjx.put_model / put_data's, and a step
    (with an auto-reset and a void step inside) traces to the same program as with the state merge written
    as it was before physics_impl existed: the same jaxpr is the same computation, bit for bit."""
    import mujoco
    from mujoco import mjx

    env = make_env("PLS", EnvConfig(episode_length=1))
    assert not env._warp and env.sys.impl.value == "jax" and env._init_data.impl.value == "jax"
    d = mujoco.MjData(env.mj_model)
    d.qpos[:] = go2.DEFAULT_QPOS
    mujoco.mj_forward(env.mj_model, d)
    for mine, theirs in ((env.sys, mjx.put_model(env.mj_model)), (env._init_data, mjx.put_data(env.mj_model, d))):
        assert jax.tree.structure(mine) == jax.tree.structure(theirs)
        assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(jax.tree.leaves(mine), jax.tree.leaves(theirs)))
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    act = jnp.ones((2, env.action_size))
    now = str(jax.make_jaxpr(jax.vmap(env.step))(s, act))

    def before(cond, a, b):  # what _physics and _auto_reset wrote inline before physics_impl
        return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)

    env._select = before
    assert str(jax.make_jaxpr(jax.vmap(env.step))(s, act)) == now


def test_buffer_sizes_bound_every_floor_contact():
    """One contact per colliding robot sphere (the floor is its only partner), 4 rows each (pyramidal cone,
    condim 3): the feet model 4 contacts and 16 rows a world (MJX JAX's constraint count), 'all' 23 and 92."""
    assert warp_physics.buffer_sizes(go2.load_model("feet"), 10) == (40, 16)
    assert warp_physics.buffer_sizes(go2.load_model("all"), 3) == (69, 92)
    with pytest.raises(ValueError, match="worlds=0"):
        warp_physics.buffer_sizes(go2.load_model("feet"), 0)


def test_randomized_model_fields_are_the_ones_warp_must_batch():
    """randomization.MODEL_FIELDS are exactly the model fields apply_model_params changes, MJX's Warp vmap
    batches all three, and a field it does not batch is refused by name."""
    env = make_env("PLS", EnvConfig())
    params = randomization.sample_model_params(jax.random.PRNGKey(1), env.config.domain_rand, env._nominal)
    sys2 = randomization.apply_model_params(env.sys, params, env.config.domain_rand, env._trunk, env._hips)
    def flat(m):
        return {jax.tree_util.keystr(k): v for k, v in jax.tree_util.tree_flatten_with_path(m)[0]}

    a, b = flat(env.sys), flat(sys2)
    changed = sorted(k for k in a if not np.array_equal(np.asarray(a[k]), np.asarray(b[k])))
    assert changed == sorted(f".{f}" for f in randomization.MODEL_FIELDS)
    warp_physics.check_batchable(randomization.MODEL_FIELDS)
    with pytest.raises(ValueError, match=r"model fields \['M_colind'\] per env"):
        warp_physics.check_batchable(("body_mass", "M_colind"))


def test_train_many_sizes_warp_for_the_whole_program_on_one_device():
    from vs_paper.training.trainer import _warp_worlds

    cfg = dataclasses.replace(TrainConfig(), num_envs=8)
    assert _warp_worlds(EnvConfig(), cfg, 3, 1) == {}
    assert _warp_worlds(EnvConfig(physics_impl="warp"), cfg, 3, 1) == {"worlds": 24}
    with pytest.raises(ValueError, match="runs on one device"):
        _warp_worlds(EnvConfig(physics_impl="warp"), cfg, 3, 2)


@pytest.mark.slow
@needs_warp
def test_warp_steps_the_jax_physics_with_auto_resets(monkeypatch):
    """On Warp's CPU device: 3 steps with DR on and a 2-step episode (an auto-reset merges Warp's data) match
    JAX's within float rounding, and the buffers are not overflowed."""
    monkeypatch.setenv(warp_physics.CPU_ENV, "1")
    n, cfg = 4, EnvConfig(episode_length=2)
    envs = {"jax": make_env("PLS", cfg), "warp": make_env("PLS", dataclasses.replace(cfg, physics_impl="warp"), worlds=n)}
    acts = 0.3 * jax.random.normal(jax.random.PRNGKey(2), (3, n, envs["jax"].action_size))
    out = {}
    for name, env in envs.items():
        s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), n))
        step = jax.jit(jax.vmap(env.step))
        out[name] = []
        for a in acts:
            s = step(s, a)
            out[name].append((np.asarray(s.pipeline_state.qpos), np.asarray(s.done), np.asarray(s.metrics["nan"]),
                              np.asarray(s.reward)))
    for (qj, dj, _, rj), (qw, dw, nw, rw) in zip(out["jax"], out["warp"]):
        np.testing.assert_allclose(qw, qj, atol=1e-5)
        # the reward too: the com term reads subtree_com, which Warp divides by body_subtreemass
        np.testing.assert_allclose(rw, rj, atol=1e-6)
        assert np.array_equal(dw, dj) and not nw.any()
    assert out["warp"][1][1].all()  # every env timed out at step 2 and was reset


@pytest.mark.slow
@needs_warp
def test_warp_warns_of_lost_contacts_only_not_of_a_solver_at_its_cap(monkeypatch, capfd):
    """With the solver capped at 1 iteration and the feet pressed into the floor, the solver stops at its
    caps (flagged in ``overflow``): MuJoCo Warp's own default prints a line for it (the control), the model
    :func:`warp_physics.put` gives prints none."""
    import ctypes

    import mujoco
    from mujoco import mjx

    monkeypatch.setenv(warp_physics.CPU_ENV, "1")
    m = go2.load_model()
    m.opt.iterations, m.opt.ls_iterations = 1, 1
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[2] -= 0.02
    step = jax.jit(mjx.step)
    printed = {}
    for name, warn in (("default", int(mjx.put_model(m, impl="warp").opt._impl.warn_overflow)), ("put", None)):
        mx, dx = warp_physics.put(m, d, worlds=1)
        if warn is None:
            assert mx.opt._impl.warn_overflow == warp_physics.LOST
        else:
            mx = mx.replace(opt=mx.opt.replace(_impl=mx.opt._impl.replace(warn_overflow=warn)))
        capfd.readouterr()
        for _ in range(5):
            dx = step(mx, dx)
        jax.block_until_ready(dx.qpos)
        ctypes.CDLL(None).fflush(None)  # Warp's CPU kernels printf into C's buffered stdout
        out = capfd.readouterr()
        printed[name] = [ln for ln in (out.out + out.err).splitlines() if "limit reached" in ln]
        assert int(np.asarray(dx._impl.overflow).max()) & ~warp_physics.LOST, name  # the caps were hit
    assert printed["default"] and not printed["put"]


def test_warp_gets_the_subtree_masses_of_the_randomized_masses():
    """MuJoCo Warp (like C MuJoCo) divides the subtree CoM by the model's body_subtreemass, which MJX's JAX
    com_pos does not read: the warp env sets it from each env's masses, equal to what C MuJoCo's
    mj_setConst computes from the same masses."""
    import mujoco
    import mujoco.mjx.warp.types as wtypes
    from mujoco import mjx

    m = go2.load_model()
    s = go2.subtree_matrix(m)
    np.testing.assert_allclose(s @ m.body_mass, m.body_subtreemass, rtol=1e-6)
    mass = m.body_mass.copy()
    mass[1] *= 1.2  # the trunk: every robot body is below it
    mass[2] += 0.5
    m2 = go2.load_model()
    m2.body_mass[:] = mass
    d2 = mujoco.MjData(m2)
    mujoco.mj_setConst(m2, d2)
    sys = mjx.put_model(m).tree_replace({"body_mass": jnp.asarray(mass, jnp.float32)})
    np.testing.assert_allclose(np.asarray(warp_physics.with_subtree_mass(sys, s).body_subtreemass), m2.body_subtreemass,
                               rtol=1e-6)
    assert not np.allclose(m2.body_subtreemass, m.body_subtreemass)  # the masses moved it: the test can fail
    assert wtypes._BATCH_DIM["Model"][warp_physics.SUBTREE_MASS]  # MJX's Warp vmap batches it per env


def _wheel(path: Path, module: str) -> Path:
    """A minimal pure-Python wheel of ``module`` (a stand-in for warp-lang's) with a payload to cut."""
    whl = path / f"{module}-1.0-py3-none-any.whl"
    body = f"VALUE = 7\nPAD = {'x' * 5000!r}\n"
    files = {f"{module}.py": body, f"{module}-1.0.dist-info/METADATA": f"Metadata-Version: 2.1\nName: {module}\nVersion: 1.0\n",
             f"{module}-1.0.dist-info/WHEEL": "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n"}
    record = "".join(f"{n},,\n" for n in files) + f"{module}-1.0.dist-info/RECORD,,\n"
    with zipfile.ZipFile(whl, "w", zipfile.ZIP_STORED) as z:
        for n, t in files.items():
            z.writestr(n, t)
        z.writestr(f"{module}-1.0.dist-info/RECORD", record)
    return whl


def test_warp_sh_carries_a_wheel_in_pieces_and_installs_it_after_the_last(tmp_path):
    """split cuts the wheel into one folder a piece, each with the sha256 MANIFEST; piece, called once per
    folder from a fresh tree (as each device call's copy is), keeps them in PARTS, says what is still to
    carry, and after the last verifies, joins and installs into SITE; a corrupt piece is refused."""
    repo = tmp_path / "repo"
    shutil.copytree(ROOT / "scripts", repo / "scripts")
    (repo / ".whl_warp" / "full").mkdir(parents=True)
    whl = _wheel(repo / ".whl_warp" / "full", "fakewarp")
    sha = hashlib.sha256(whl.read_bytes()).hexdigest()
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "PIECE": "2K", "HOME": str(tmp_path),
           "PARTS": str(tmp_path / "parts"), "SITE": str(tmp_path / "site")}
    r = subprocess.run(["bash", "scripts/warp.sh", "split"], cwd=repo, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    pieces = sorted((repo / ".whl_warp").glob("p[0-9]*"), key=lambda p: int(p.name[1:]))
    assert len(pieces) == -(-whl.stat().st_size // 2048) >= 3
    assert f"{sha}  {whl.name}" in (pieces[0] / "MANIFEST").read_text()
    assert b"".join((p / f"{whl.name}.part{p.name[1:]}").read_bytes() for p in pieces) == whl.read_bytes()
    (tmp_path / "site").mkdir()  # gpu.sh's wheels are there already: only the carried one is installed
    for i, p in enumerate(pieces):
        call = tmp_path / f"call{i}"
        shutil.copytree(repo / "scripts", call / "scripts")
        shutil.copytree(p, call / ".whl_warp" / p.name)
        r = subprocess.run(["bash", "scripts/warp.sh", "piece"], cwd=call, env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        if i < len(pieces) - 1:
            assert r.stdout.strip().endswith("still to carry: " + " ".join(q.name for q in pieces[i + 1:]))
    assert "installed into" in r.stdout and (tmp_path / "site" / "fakewarp.py").is_file()
    (tmp_path / "parts" / f"{whl.name}.part2").write_bytes(b"corrupt")
    r = subprocess.run(["bash", "scripts/warp.sh", "install"], cwd=call, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "a piece is corrupt" in r.stderr


def test_warp_sh_run_checks_then_benchmarks_into_out(tmp_path):
    """run (with a stand-in python3 and nvidia-smi): the env check, then warp_check.py with the shipped policy
    and train_throughput.py with the 4- and 7-policy programs under jax and warp, each into $OUT; no COMMIT
    or no installed warp: refused."""
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    (bin_ / "python3").write_text('#!/bin/sh\necho "python3 $*" >> "$CALLS"\n')
    (bin_ / "nvidia-smi").write_text("#!/bin/sh\necho 'NVIDIA H100, 575.57'\n")
    for f in bin_.iterdir():
        f.chmod(0o755)
    site, out = tmp_path / "site", tmp_path / "out"
    site.mkdir(), out.mkdir()
    env = {"PATH": f"{bin_}:/usr/bin:/bin", "SITE": str(site), "OUT": str(out), "CALLS": str(tmp_path / "calls"),
           "RUN": str(tmp_path / "run"), "HOME": str(tmp_path)}
    r = subprocess.run(["bash", "scripts/warp.sh", "run"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "set COMMIT" in r.stderr
    r = subprocess.run(["bash", "scripts/warp.sh", "run"], cwd=ROOT, env={**env, "COMMIT": "abc"}, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode != 0 and "warp-lang is not installed" in r.stderr
    (site / ".warp_installed").touch()
    r = subprocess.run(["bash", "scripts/warp.sh", "run"], cwd=ROOT, env={**env, "COMMIT": "abc"}, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "driver 575.57 is older than R580" in r.stderr  # PyPI's warp-lang needs R580: said at once
    calls = (tmp_path / "calls").read_text().splitlines()
    assert calls[0] == "python3 -" and "benchmarks/warp_check.py --envs 4096 --steps 500" in calls[1]
    assert "--policy data/policies/PLS/seed0" in calls[1] and f"--json {out}/warp_check.json" in calls[1]
    assert calls[2].endswith("benchmarks/train_throughput.py --iterations 10 --walk-iterations 0 --program 4 "
                             "--program 7 --impl jax --impl warp")  # the first 4 and all 7 of paper.POLICIES
    assert (out / "warp_check.txt").read_text().startswith("commit abc")
    assert (out / "warp_throughput.txt").read_text().startswith("commit abc")
    # the two halves alone: physics (with a note on what shares the card), throughput
    (tmp_path / "calls").unlink()
    r = subprocess.run(["bash", "scripts/warp.sh", "physics"], cwd=ROOT, env={**env, "COMMIT": "abc", "NOTE": "beside x"},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    calls = (tmp_path / "calls").read_text().splitlines()
    assert len(calls) == 2 and "benchmarks/warp_check.py" in calls[1]
    assert (out / "warp_check.txt").read_text().startswith("commit abc (beside x)")
    (tmp_path / "calls").unlink()
    r = subprocess.run(["bash", "scripts/warp.sh", "throughput"], cwd=ROOT, env={**env, "COMMIT": "abc", "PROGRAMS": "7"},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    calls = (tmp_path / "calls").read_text().splitlines()
    assert len(calls) == 2 and calls[1].endswith("--walk-iterations 0 --program 7 --impl jax --impl warp")


@pytest.mark.slow  # 4 programs compiled at tiny size: minutes on a 2-core CPU (make test SLOW=1)
def test_warp_check_compares_jax_with_another_implementation(tmp_path, capsys):
    """The main path at tiny size against JAX with the dense Jacobian (the same physics up to rounding, on a
    CPU): the trajectories differ by float rounding only, so a tolerance of 0 fails them and the verdict."""
    wc = load_module(ROOT / "benchmarks" / "warp_check.py", "warp_check")
    res = wc.main(["--against", "dense", "--traj-envs", "2", "--traj-steps", "3", "--envs", "3", "--steps", "3",
                   "--tol-qpos", "0", "--json", str(tmp_path / "r.json")])
    t = res["trajectory"]
    assert len(t["qpos"]) == 3 and 0 < max(t["qpos"]) < 1e-4 and t["qpos"] == t["dense_qpos"]
    assert not t["passed"] and res["statistics"]["passed"] and not res["same"]
    assert json.loads((tmp_path / "r.json").read_text())["same"] is False
    text = capsys.readouterr().out
    assert "trajectories FAIL" in text and "statistics PASS" in text and "same physics (dense against jax): NO" in text
    assert set(res["statistics"]["rows"]) == set(wc.STATS)
    terms = res["statistics"]["term_rows"]  # each weighted reward term, as a diagnostic beside the verdict
    assert {"reward/tracking_lin_vel", "reward/com"} <= set(terms) and all(t.startswith("reward/") for t in terms)
    assert "reward terms (per-step means, the same test; not part of the verdict): " in text


def test_equivalence_is_within_a_tenth_of_an_sd_or_not():
    wc = load_module(ROOT / "benchmarks" / "warp_check.py", "warp_check")
    rng = np.random.default_rng(0)
    a = rng.normal(0.3, 0.01, 4000)
    assert wc.equivalence(a, a + rng.normal(0, 0.001, 4000), 0.1)["same"]  # noise, no shift
    assert not wc.equivalence(a, a + 0.003, 0.1)["same"]  # a shift of 0.3 sd
    r = wc.equivalence(np.zeros(4000), np.r_[np.ones(2), np.zeros(3998)], 0.1)  # 2 falls in 4000 envs against 0
    assert r["bound"] > 0 and r["same"]
    assert not wc.equivalence(np.zeros(100), np.r_[np.ones(20), np.zeros(80)], 0.1)["same"]


def test_train_throughput_runs_each_program_under_each_impl(capsys):
    tt = load_module(ROOT / "benchmarks" / "train_throughput.py", "train_throughput")
    seen = []

    class R:
        def __init__(self, sps):
            self.metrics = [{"steps_per_s": 0.0, "wall_s": 5.0}] + [{"steps_per_s": sps, "wall_s": 1.0}] * 3

    def fake(names, env_cfg, cfg, tmp, progress):
        seen.append((names, env_cfg.physics_impl, cfg.num_envs))
        return {n: R(1000.0 if env_cfg.physics_impl == "jax" else 1600.0) for n in names}

    rows = tt.throughput_rows(fake, [("PLS", "P20")], ["jax", "warp"], 8, 3)
    assert seen == [(("PLS", "P20"), "jax", 8), (("PLS", "P20"), "warp", 8)]
    tt.print_throughput(rows, True)
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "| 2 (PLS P20) | 16 | 1,600 | 3,200 | 5 | 0 | warp | 1.60x |"
    assert tt.throughput_rows(fake, [("PLS",)], [None], 8, 3, ["physics_impl=warp"])[0]["impl"] == "warp"
    tt.print_throughput(rows[:1], False)  # without --impl: the table as it was
    assert capsys.readouterr().out.splitlines()[2] == "| 2 | 16 | 1,000 | 2,000 | 5 | 0 |"


def _overflow_bits() -> dict[str, int]:
    """MJX's vendored MuJoCo Warp ``OverflowType`` bits, read from its source (importing it needs warp)."""
    import re

    import mujoco.mjx

    src = (Path(mujoco.mjx.__file__).parent / "third_party/mujoco_warp/_src/types.py").read_text()
    body = src.split("class OverflowType", 1)[1].split("ALL =", 1)[0]
    return {k: 1 << int(v) for k, v in re.findall(r"^\s+([A-Z_]+) = 1 << (\d+)$", body, re.M)}


def test_overflowed_means_a_full_buffer_not_a_solver_at_its_cap():
    bits = _overflow_bits()
    lost = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD", "HFIELD", "NVMAX", "EPA_HORIZON")
    assert warp_physics.LOST == sum(bits[k] for k in lost)

    def fake(flag):  # a stand-in for mjx.Data: only its _impl.overflow is read
        return type("D", (), {"_impl": type("I", (), {"overflow": jnp.asarray(flag)})})()

    for name in lost:
        assert bool(warp_physics.overflowed(fake(bits[name]))), name
    # the Newton solver at its 6/6 caps, as MJX's JAX solver is without a flag: not a physics failure
    for name in ("ITERATIONS", "LS_ITERATIONS"):
        assert not bool(warp_physics.overflowed(fake(bits[name]))), name
    assert bool(warp_physics.overflowed(fake(bits["LS_ITERATIONS"] | bits["NARROWPHASE"])))


def test_gpu_default_is_warp_only_on_one_gpu_with_warp_there(monkeypatch):
    if jax.default_backend() != "gpu":
        assert warp_physics.gpu_default() == ("jax", f"jax's backend is {jax.default_backend()}")
    monkeypatch.setattr(warp_physics.jax, "default_backend", lambda: "gpu")
    impl, why = warp_physics.gpu_default(devices=2)
    assert impl == "jax" and "one device" in why
    monkeypatch.setattr(warp_physics, "check_available", lambda: (_ for _ in ()).throw(RuntimeError("no warp-lang")))
    assert warp_physics.gpu_default() == ("jax", "no warp-lang")
    monkeypatch.setattr(warp_physics, "check_available", lambda: None)
    fake_wp = type(sys)("warp")
    for cuda, want in ((False, "jax"), (True, "warp")):
        fake_wp.is_cuda_available = lambda cuda=cuda: cuda
        monkeypatch.setitem(sys.modules, "warp", fake_wp)
        impl, why = warp_physics.gpu_default(devices=1)
        assert impl == want, why
    assert "2.3x (H200) to 2.5x (H100)" in why


def test_a_new_gpu_run_gets_the_gpu_default_unless_it_names_its_physics(monkeypatch, capsys):
    from vs_paper.training import cli

    seen = {}
    monkeypatch.setattr(cli, "train_many", lambda policies, env_cfg, cfg, *a, **k: seen.update(env=env_cfg) or {})
    cli.main(["--policies", "PLS"])  # a CPU: the program it always was, and no word of it
    assert seen["env"].physics_impl == "jax" and "physics_impl" not in capsys.readouterr().out
    monkeypatch.setattr(cli.jax, "default_backend", lambda: "gpu")
    asked = []
    monkeypatch.setattr(warp_physics, "gpu_default", lambda devices: asked.append(devices) or ("warp", "the reason"))
    cli.main(["--policies", "PLS", "P20", "--devices", "1"])
    assert seen["env"].physics_impl == "warp" and asked == [1]
    assert "physics_impl=warp: the reason" in capsys.readouterr().out
    cli.main(["--policies", "PLS", "--set", "physics_impl=jax"])  # named: kept, and gpu_default not asked
    assert seen["env"].physics_impl == "jax" and asked == [1]
    a = cli.parser().parse_args(["--policies", "PLS", "--resume"])
    assert cli._physics_layer(a, {}, {}) == {}  # a resume keeps its saved physics
    monkeypatch.setattr(warp_physics, "gpu_default", lambda devices: ("jax", "no warp here"))
    cli.main(["--policies", "PLS"])
    assert seen["env"].physics_impl == "jax" and "physics_impl=jax: no warp here" in capsys.readouterr().out


def test_make_venv_warp_installs_the_pinned_warp_lang_over_the_gpu_venv():
    lock = (ROOT / "environment.warp.lock").read_text()
    assert f"{warp_physics.WARP_LANG} \\\n    --hash=sha256:" in lock  # the version MJX pins, with its hash
    r = subprocess.run(["make", "-n", "venv", "GPU=1", "WARP=1", "STAMP="], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    gpu, warp = (r.stdout.index(f"-r environment.{x}.lock") for x in ("gpu", "warp"))
    assert gpu < warp and "touch .venv/.warp-installed" in r.stdout
    r = subprocess.run(["make", "-n", "venv", "GPU=1", "STAMP="], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert "environment.warp.lock" not in r.stdout
