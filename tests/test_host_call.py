"""A host function as a named FFI custom call (vs_paper/host_call.py) and jit with compiles shared across
processes (vs_paper/shared_jit.py): same results as jax.pure_callback / jax.jit, errors that reach the
caller, and programs a second process loads from JAX's persistent cache instead of compiling."""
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

from vs_paper import host_call, shared_jit

ROOT = Path(__file__).resolve().parent.parent


def _twice(x):
    return (np.asarray(x) * 2.0 + 1.0,)


def _program(name):
    def f(x):
        def body(c, _):
            (y,) = host_call.call(name, [jax.ShapeDtypeStruct(c.shape, c.dtype)], c)
            return jnp.sin(y), None
        return jax.lax.scan(body, x, None, length=3)[0]
    return f


def test_a_host_call_computes_what_pure_callback_does_under_jit_and_vmap():
    host_call.register("test_twice", _twice)
    x = jnp.arange(12, dtype=jnp.float32).reshape(3, 4) / 7
    pure = jax.jit(lambda x: jax.lax.scan(lambda c, _: (jnp.sin(jax.pure_callback(
        lambda a: _twice(a)[0], jax.ShapeDtypeStruct(c.shape, c.dtype), c, vmap_method="expand_dims")), None),
        x, None, length=3)[0])
    ours = jax.jit(_program("test_twice"))
    np.testing.assert_array_equal(np.asarray(ours(x)), np.asarray(pure(x)))
    np.testing.assert_array_equal(np.asarray(jax.vmap(ours)(jnp.stack([x, -x]))),
                                  np.asarray(jax.vmap(pure)(jnp.stack([x, -x]))))


def test_a_failing_host_function_raises_in_the_caller_with_its_message():
    def bad(x):
        raise RuntimeError("the engine broke")

    host_call.register("test_bad", bad)
    host_call.register("test_wrong_shape", lambda x: (np.zeros(3, np.float32),))
    f = jax.jit(lambda x: host_call.call("test_bad", [jax.ShapeDtypeStruct(x.shape, x.dtype)], x)[0])
    with pytest.raises(Exception, match="host call test_bad failed: RuntimeError: the engine broke"):
        np.asarray(f(jnp.ones(4)))
    g = jax.jit(lambda x: host_call.call("test_wrong_shape", [jax.ShapeDtypeStruct(x.shape, x.dtype)], x)[0])
    with pytest.raises(Exception, match=r"test_wrong_shape result 0: float32\[3\] where the program expects float32\[4\]"):
        np.asarray(g(jnp.ones(4)))
    with pytest.raises(KeyError, match="no host function registered as 'test_nobody'"):
        host_call.call("test_nobody", [jax.ShapeDtypeStruct((1,), jnp.float32)], jnp.ones(1))


def test_registering_a_name_again_replaces_its_function():
    host_call.register("test_replace", lambda x: (np.asarray(x) + 1,))
    f = jax.jit(lambda x: host_call.call("test_replace", [jax.ShapeDtypeStruct(x.shape, x.dtype)], x)[0])
    assert float(f(jnp.zeros(1))[0]) == 1.0
    host_call.register("test_replace", lambda x: (np.asarray(x) + 5,))
    assert float(f(jnp.zeros(1))[0]) == 5.0  # the compiled program calls the function by name


def test_shared_jit_gives_jax_jits_bits_with_one_program_per_signature():
    f = shared_jit.jit(lambda a, b: jnp.tanh(a @ b).sum(0) + a[0])
    g = jax.jit(lambda a, b: jnp.tanh(a @ b).sum(0) + a[0])
    a, b = jax.random.normal(jax.random.PRNGKey(0), (5, 5)), jax.random.normal(jax.random.PRNGKey(1), (5, 5))
    np.testing.assert_array_equal(np.asarray(f(a, b)), np.asarray(g(a, b)))
    f(a + 1, b)
    assert f.n_programs() == 1
    f(a[:4, :4], b[:4, :4])
    assert f.n_programs() == 2


_CHILD = textwrap.dedent("""
    import json, sys, time
    import jax, jax.numpy as jnp, numpy as np
    from vs_paper import host_call, shared_jit
    events = []
    jax.monitoring.register_event_listener(lambda e, **k: events.append(e))
    host_call.register("test_child", lambda x: (x * 2.0,))

    def f(x):
        def body(c, _):
            (y,) = host_call.call("test_child", [jax.ShapeDtypeStruct(c.shape, c.dtype)], c)
            return jnp.sin(y) @ jnp.cos(y).T, None
        return jax.lax.scan(body, x, None, length=4)[0]

    if sys.argv[1] == "pure":  # the same program through jax.pure_callback
        def f(x):
            def body(c, _):
                y = jax.pure_callback(lambda a: np.asarray(a) * 2.0, jax.ShapeDtypeStruct(c.shape, c.dtype), c)
                return jnp.sin(y) @ jnp.cos(y).T, None
            return jax.lax.scan(body, x, None, length=4)[0]
    while time.time() < float(sys.argv[2]):  # both children compile at the same moment
        time.sleep(0.01)
    out = shared_jit.jit(f)(np.eye(8, dtype=np.float32) / 3)  # numpy in and out: no other program to cache
    print(json.dumps({"hits": events.count("/jax/compilation_cache/cache_hits"),
                      "sum": float(np.asarray(out).sum())}))
""")


def _children(kind: str, cache: Path, n: int = 2) -> list[dict]:
    import time

    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAX_COMPILATION_CACHE_DIR": str(cache),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0", "PYTHONPATH": str(ROOT)}
    start = time.time() + 8.0  # after both have imported jax
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, kind, str(start)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(n)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
        outs.append(json.loads(out.strip().splitlines()[-1]))
    return outs


def test_two_processes_compile_a_host_call_program_once(tmp_path):
    """Started together, one process compiles the program and the other loads it from the cache (the lock);
    with jax.pure_callback neither can (JAX never caches a program with a host callback)."""
    ours = _children("ffi", tmp_path / "ffi")
    assert sorted(o["hits"] for o in ours) == [0, 1] and ours[0]["sum"] == ours[1]["sum"]
    pure = _children("pure", tmp_path / "pure")
    assert [o["hits"] for o in pure] == [0, 0] and pure[0]["sum"] == ours[0]["sum"]


_EXIT = textwrap.dedent("""
    import time, jax, jax.numpy as jnp, numpy as np
    from vs_paper import host_call
    host_call.register("test_slow", lambda x: (time.sleep(0.3) or np.asarray(x) + 1,))

    def f(x):
        def body(c, _):
            (y,) = host_call.call("test_slow", [jax.ShapeDtypeStruct(c.shape, c.dtype)], c)
            return y @ jnp.ones((64, 64)) / 64, None
        return jax.lax.scan(body, x, None, length=4)[0]

    y = jax.jit(f)(jnp.ones((64, 64)))  # dispatched, still running, never waited for
    print("dispatched", flush=True)
""")


def test_a_process_exits_while_its_host_call_program_still_runs():
    """XLA runs the program asynchronously; at exit the handler would wait for the interpreter lock that
    the exiting interpreter holds (a hang, measured: killed after 40 s) without the exit hook."""
    res = subprocess.run([sys.executable, "-c", _EXIT], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0 and res.stdout.strip() == "dispatched", res.stderr[-2000:]
