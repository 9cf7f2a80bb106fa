"""Env control steps/s per stiffness mode vs raw ``mjx.step`` of the same model, in one process.

    python benchmarks/env_throughput.py --num-envs 4096 8192 --modes PLS P20 --steps 100

Prints a markdown table: full env (DR, pushes, delay, rewards, auto-reset on) control steps/s, raw
physics steps/s, the raw rate divided by the substeps (the env's ceiling) and the ratio env / ceiling.
"""
from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp


def _time(fn, state, steps):
    state = fn(state)  # compile + warm up
    jax.block_until_ready(state)
    t = time.perf_counter()
    for _ in range(steps):
        state = fn(state)
    jax.block_until_ready(state)
    return time.perf_counter() - t


def main(argv=None):
    from mujoco import mjx

    from vs_paper import go2
    from vs_paper.env import make_env

    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, nargs="+", default=[4096])
    p.add_argument("--modes", nargs="+", default=["PLS"])
    p.add_argument("--steps", type=int, default=100, help="control steps timed per measurement")
    a = p.parse_args(argv)
    rows = []
    for n in a.num_envs:
        env0 = make_env(a.modes[0])
        sys = env0.sys
        data = jax.vmap(lambda _: env0._init_data)(jnp.arange(n))
        raw = jax.jit(jax.vmap(lambda d: mjx.step(sys, d)))
        t_raw = _time(raw, data, a.steps * go2.N_SUBSTEPS)
        raw_sps = n * a.steps * go2.N_SUBSTEPS / t_raw
        for mode in a.modes:
            env = make_env(mode)
            state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
            act = jnp.zeros((n, env.action_size))
            step = jax.jit(lambda s: jax.vmap(env.step)(s, act))
            t_env = _time(step, state, a.steps)
            env_sps = n * a.steps / t_env
            ceil = raw_sps / go2.N_SUBSTEPS
            rows.append((mode, n, env_sps, raw_sps, ceil, env_sps / ceil))
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}")
    print("| mode | envs | env ctrl steps/s | raw mjx.step/s | raw/4 (ceiling) | env / ceiling |")
    print("|---|---|---|---|---|---|")
    for mode, n, e, r, c, q in rows:
        print(f"| {mode} | {n} | {e:,.0f} | {r:,.0f} | {c:,.0f} | {q:.2f} |")


if __name__ == "__main__":
    main()
