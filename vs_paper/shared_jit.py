"""``jax.jit`` whose compilations are shared by the processes of one run instead of repeated in each.

The evaluation's worker processes (``worker_pool.run_jobs``) start together and need the same programs:
each would compile the same rollout at the same moment, ≈ 12 CPU-s a program, before JAX's persistent
cache (``JAX_COMPILATION_CACHE_DIR``) holds it for anyone. :func:`jit` compiles a program ahead of its
first call under a lock file of its own in that cache's folder: the first process compiles and writes
the cache, the others wait for the lock and then load the program from the cache. The program is the
same either way (the cache hands back what the compiler made), so results keep their bits. Without a
cache folder it is plain ``jax.jit`` compiled ahead of time.

A call returns once its program has run, as a program with a ``jax.pure_callback`` does: XLA dispatches
a program with a named host call (:mod:`vs_paper.host_call`) asynchronously, so without the wait a host
function could run after its caller has left the context it set up for it (e.g.
``CPhysics.restarted_frozen``).
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
from pathlib import Path

import jax
import numpy as np

LOCKS = "vs_paper_locks"  # the lock files' folder inside the compilation cache's


def _signature(args) -> tuple:
    """What a compiled program is specific to: the arguments' tree, shapes, dtypes and weak types."""
    leaves, tree = jax.tree.flatten(args)
    return tree, tuple((np.shape(x), x.dtype if hasattr(x, "dtype") else np.result_type(x),
                        bool(getattr(x, "weak_type", False))) for x in leaves)


@contextlib.contextmanager
def _program_lock(text: str):
    """An exclusive lock across processes, one per program text; none without a compilation cache."""
    cache = os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir
    if not cache:
        yield
        return
    folder = Path(cache) / LOCKS
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / (hashlib.sha256(text.encode()).hexdigest()[:32] + ".lock")
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class jit:
    """``jit(fn)(*args)``: ``jax.jit(fn)(*args)``, with each argument signature's program compiled once per
    run (module doc). Positional arguments only; none of them static."""

    def __init__(self, fn):
        self._jitted = jax.jit(fn)
        self._programs: dict = {}

    def n_programs(self) -> int:
        """How many programs (argument signatures) this function has compiled in this process."""
        return len(self._programs)

    def __call__(self, *args):
        key = _signature(args)
        program = self._programs.get(key)
        if program is None:
            lowered = self._jitted.lower(*args)
            with _program_lock(lowered.as_text()):
                program = self._programs[key] = lowered.compile()
        return jax.block_until_ready(program(*args))
