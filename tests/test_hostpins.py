"""The host pins (vs_paper/hostpins.py) and what they are for: one push chunk and one tracking run give the
same bits under every host variation this machine can make (docs/model.md §10.7)."""
import json
import os
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from vs_paper import hostpins

ROOT = Path(__file__).resolve().parent.parent
V3_CPU = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma bmi1 bmi2 f16c abm movbe\n"
NO_FMA_CPU = "processor\t: 0\nflags\t\t: fpu sse2 avx f16c\n"
on_v3 = pytest.mark.skipif(not hostpins.is_x86_64_v3(), reason="needs an x86-64-v3 host (AVX2, FMA)")


def test_pinned_xla_flags_replace_the_callers_and_keep_the_rest():
    flags = hostpins.xla_flags("--xla_backend_optimization_level=0 --xla_cpu_max_isa=AVX --xla_dump_to=/tmp/x")
    assert shlex.split(flags) == ["--xla_backend_optimization_level=0", "--xla_dump_to=/tmp/x",
                                  "--xla_cpu_max_isa=AVX2", "--xla_cpu_enable_platform_dependent_math=false"]
    assert hostpins.xla_flags(flags) == flags  # applying twice changes nothing


def test_numpy_pin_only_where_the_cpu_has_x86_64_v3():
    assert hostpins.is_x86_64_v3(V3_CPU) and not hostpins.is_x86_64_v3(NO_FMA_CPU)
    cpu = {"JAX_PLATFORMS": "cpu"}
    v3 = hostpins.pinned_environment(cpu, cpuinfo=V3_CPU)
    assert v3["NPY_ENABLE_CPU_FEATURES"] == "X86_V3" and "xla_cpu_max_isa=AVX2" in v3["XLA_FLAGS"]
    assert set(hostpins.pinned_environment(cpu, cpuinfo=NO_FMA_CPU)) == {"XLA_FLAGS"}
    # JAX not told to run on the CPU (a GPU machine, whose jaxlib may not know the flags): no XLA flags
    assert set(hostpins.pinned_environment({}, cpuinfo=V3_CPU)) == {"NPY_ENABLE_CPU_FEATURES"}
    assert hostpins.pinned_environment({hostpins.SWITCH: "0", "XLA_FLAGS": "--a=1"}, cpuinfo=V3_CPU) == {}


def test_importing_vs_paper_sets_the_pins():
    code = ("import json, os, vs_paper; "
            "print(json.dumps({k: os.environ.get(k) for k in ('XLA_FLAGS', 'NPY_ENABLE_CPU_FEATURES')}))")
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_cpu_max_isa=AVX --xla_backend_optimization_level=0")
    env.pop("NPY_ENABLE_CPU_FEATURES", None)
    out = json.loads(subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True,
                                    check=True).stdout)
    assert out["XLA_FLAGS"] == hostpins.xla_flags("--xla_backend_optimization_level=0")
    assert out["NPY_ENABLE_CPU_FEATURES"] == ("X86_V3" if hostpins.is_x86_64_v3() else None)


def test_pins_reach_the_compiler(tmp_path):
    """XLA compiles with the pinned flags (it aborts on a flag this jaxlib does not know)."""
    code = "import vs_paper, jax, jax.numpy as jnp; print(jax.jit(lambda a: a @ a)(jnp.ones((64, 64))).sum())"
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=f"--xla_dump_to={tmp_path}")
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    (opts,) = [p.read_text() for p in tmp_path.glob("*jit__lambda*.debug_options")]
    assert 'xla_cpu_max_isa: "AVX2"' in opts and "xla_cpu_enable_platform_dependent_math: false" in opts


# one narrow-DR push chunk (what push_trials runs per chunk) and one tracking run, saved bit for bit
RUN = textwrap.dedent("""
    import os, sys
    cpus = os.environ.get("BITS_CPUS")
    if cpus:  # before jax starts its thread pools: a host with fewer cores
        os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
    import dataclasses
    import numpy as np
    from vs_paper import evaluate, randomization
    from vs_paper.checkpoint import load_policy

    params, env_cfg, _, meta = load_policy("data/policies/PLS/seed0")
    push = dataclasses.replace(randomization.PUSH_TEST, force=(50.0, 300.0))
    env = evaluate._env_for(meta["mode"], env_cfg, "c", domain_rand=randomization.PUSH_TEST_DR, push=push,
                            command=(0.3, 0.0, 0.0))
    (ps, info, obs, fell), _ = env.run(250, ())(params, evaluate._reset(env, 3, 7))
    tr = evaluate.tracking(meta["mode"], params, speeds=(0.5,), n_headings=4, seconds=2.0, base_config=env_cfg,
                           engine="c")[0]
    np.savez(sys.argv[1], qpos=np.asarray(ps.qpos), qvel=np.asarray(ps.qvel), obs=np.asarray(obs),
             fell=np.asarray(fell), tracking=[tr["tracking_error"], tr["vector_error"], tr["cot"],
                                             *tr["heading_tracking_error"], *tr["heading_cot"]])
""")


def _unpinned_flags() -> str:
    """This process's XLA flags (the caller's, e.g. make test's -O0) without the pins it added."""
    return " ".join(f for f in shlex.split(os.environ.get("XLA_FLAGS", ""))
                    if f.lstrip("-").partition("=")[0] not in hostpins.XLA_PINS)


def _start(out: Path, cache: Path, **env):
    """The push chunk and tracking run in a fresh process, with its own compilation cache (a host compiles
    its own programs), from this process's environment without the pins it added."""
    base = {k: v for k, v in os.environ.items() if k not in hostpins.V3_PINS}
    base.update(XLA_FLAGS=_unpinned_flags(), JAX_PLATFORMS="cpu", JAX_COMPILATION_CACHE_DIR=str(cache),
                JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    base.update(env)
    return subprocess.Popen([sys.executable, "-c", RUN, str(out)], env=base, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _finish(proc, out: Path) -> dict:
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


def _same_bits(a: dict, b: dict) -> list[str]:
    """The arrays that are not bitwise equal."""
    return [k for k in a if a[k].tobytes() != b[k].tobytes()]


@on_v3
def test_pinned_runs_are_bitwise_on_another_core_count_and_blas(tmp_path):
    """The pinned push chunk and tracking run on this host, and on "another host" with one core, OpenBLAS
    detecting another core type, compiling its own programs: the same bits."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    here = _start(tmp_path / "here.npz", tmp_path / "cache_here")
    other = _start(tmp_path / "other.npz", tmp_path / "cache_other", BITS_CPUS=str(cpu),
                   OPENBLAS_CORETYPE="Sandybridge")
    a, b = _finish(here, tmp_path / "here.npz"), _finish(other, tmp_path / "other.npz")
    assert np.abs(a["qpos"]).max() > 0 and len(a["tracking"]) == 11
    assert _same_bits(a, b) == []


@pytest.mark.slow
@on_v3
def test_without_fma_the_bits_differ(tmp_path):
    """A host without FMA (XLA capped at AVX, no pins) computes other bits: XLA fuses a*b+c into one
    rounding where the target has FMA, and no pin can give a host an instruction it lacks (§10.7). Also
    shows that this comparison sees an instruction-set difference."""
    here = _start(tmp_path / "here.npz", tmp_path / "cache_here")
    flags = (_unpinned_flags() + " --xla_cpu_max_isa=AVX").strip()
    avx = _start(tmp_path / "avx.npz", tmp_path / "cache_avx", VS_PAPER_HOST_PINS="0", XLA_FLAGS=flags)
    a, b = _finish(here, tmp_path / "here.npz"), _finish(avx, tmp_path / "avx.npz")
    assert {"qpos", "tracking"} <= set(_same_bits(a, b))
