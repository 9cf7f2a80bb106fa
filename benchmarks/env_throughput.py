"""Env control steps/s: one stiffness mode, and all seven paper policies in one program, against raw
``mjx.step`` of the same model, in one process.

    python benchmarks/env_throughput.py --num-envs 4096 --modes PLS --tasks 7 --steps 50

Prints a markdown table, each row as soon as it is measured. "full env" = DR, pushes, delay, rewards, auto-reset
on. "raw physics" runs a jitted ``lax.fori_loop`` of 4 plain ``mjx.step`` substeps per call (one control step's physics with no
PD law, rewards or randomization), which is the env's ceiling. The tasks row steps ``--tasks`` policies'
envs (``num_envs`` each, actions padded to the largest mode) in one batch, as ``train_many`` does.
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
    from vs_paper.env import EnvConfig, make_env
    from vs_paper.paper import POLICIES as PAPER_POLICIES
    from vs_paper.policies import policy_spec

    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, nargs="+", default=[4096])
    p.add_argument("--modes", nargs="+", default=["PLS"])
    p.add_argument("--tasks", type=int, default=0, help="also step the first N paper policies side by side")
    p.add_argument("--steps", type=int, default=50, help="control steps timed per measurement")
    p.add_argument("--solver", nargs="*", default=[], help="extra Newton iterations,ls_iterations pairs, e.g. 3,4")
    p.add_argument("--jacobian", nargs="*", default=[], choices=["dense", "sparse"],
                   help="extra rows with EnvConfig.jacobian set (same physics, other matrix layout)")
    a = p.parse_args(argv)
    variants = [("MJCF (6, 6), MJCF's jacobian (sparse)", {})]
    variants += [(f"{s}", {"solver_iterations": int(s.split(",")[0]), "ls_iterations": int(s.split(",")[1])})
                 for s in a.solver]
    variants += [(f"MJCF (6, 6), jacobian {j}", {"jacobian": j}) for j in a.jacobian]
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}")
    print("| env | envs | physics settings (solver iterations, ls; jacobian) | full env ctrl steps/s "
          "| raw physics ctrl steps/s | env / raw |")
    print("|---|---|---|---|---|---|", flush=True)

    def row(mode, n, tag, e, r):  # printed as measured: a time limit keeps the rows before it
        rs = f"{r:,.0f}" if r == r else "—"
        q = f"{e / r:.2f}" if r == r else "—"
        print(f"| {mode} | {n} | {tag} | {e:,.0f} | {rs} | {q} |", flush=True)

    for n in a.num_envs:
        for tag, kw in variants:
            cfg = EnvConfig(**kw)
            env0 = make_env(a.modes[0], cfg)
            sys = env0.sys
            data = jax.vmap(lambda _: env0._init_data)(jnp.arange(n))
            raw = jax.jit(jax.vmap(lambda d: jax.lax.fori_loop(0, go2.N_SUBSTEPS, lambda _, x: mjx.step(sys, x), d)))
            raw_sps = n * a.steps / _time(raw, data, a.steps)
            for mode in a.modes:
                env = make_env(mode, cfg)
                state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
                act = jnp.zeros((n, env.action_size))
                step = jax.jit(lambda s, env=env, act=act: jax.vmap(env.step)(s, act))
                env_sps = n * a.steps / _time(step, state, a.steps)
                row(mode, n, tag, env_sps, raw_sps)
            if a.tasks:
                names = PAPER_POLICIES[: a.tasks]
                specs = [policy_spec(x) for x in names]
                env = make_env(specs[0][0], cfg, action_size=max(make_env(m, cfg).action_size for m, _ in specs))
                tasks = jax.tree.map(lambda *x: jnp.stack(x), *[env.task_for(m, b) for m, b in specs])
                keys = jax.random.split(jax.random.PRNGKey(0), len(names) * n).reshape(len(names), n, -1)
                state = jax.jit(jax.vmap(lambda ks, t: jax.vmap(lambda k: env.reset(k, t))(ks)))(keys, tasks)
                act = jnp.zeros((len(names), n, env.action_size))
                step = jax.jit(lambda s: jax.vmap(lambda ss, aa, t: jax.vmap(lambda x, y: env.step(x, y, t))(ss, aa))(
                    s, act, tasks))
                env_sps = len(names) * n * a.steps / _time(step, state, a.steps)
                row(f"{len(names)} policies side by side", len(names) * n, tag, env_sps, float("nan"))


if __name__ == "__main__":
    main()
