"""Where one control step of the env spends its time: MJX's pipeline stages, the solver's iterations, and
what the env adds beside the physics. One process, one device, mid-walk states of a committed policy.

    python benchmarks/env_profile.py --num-envs 1000 [--mode PLS] [--policy data/policies/PLS/seed0]

The states are those of the push-test protocol (narrow DR, 0.3 m/s) after ``--warm-steps`` control steps of
the policy, so contacts and solver work are those of walking, not of a robot standing still. Prints
markdown tables:

1. each stage of ``mjx.step`` jitted on its own over the batch (ms per call), and the same minus a
   do-nothing stage's time (the cost of moving the batch's ``Data`` in and out of a jitted call);
2. ``mjx.step`` with the solver's iteration cap lowered (``--solver-iterations``): how much of the solve
   the iterations are (the env's own setting is the first row);
3. one env control step (policy, PD law, DR, delay, pushes, observations, ``go2.N_SUBSTEPS`` physics
   substeps) against those substeps alone.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import time

import numpy as np


def _timer(fn, x, repeats: int) -> float:
    """Median wall time of ``repeats`` calls, each waited for, after one warm-up (compiling) call [ms]:
    the median, so that a call slowed by something else on the machine does not move the figure."""
    import jax

    jax.block_until_ready(fn(x))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(x))
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def main(argv=None):
    import jax
    from mujoco import mjx
    from mujoco.mjx._src import collision_driver, constraint, passive, sensor, smooth, solver
    from mujoco.mjx._src import forward as fwd

    from vs_paper import evaluate, go2, ppo, randomization
    from vs_paper.checkpoint import load_policy

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--num-envs", type=int, default=1000)
    p.add_argument("--mode", default="PLS")
    p.add_argument("--policy", default=None, help="policy folder (default data/policies/<mode>/seed0)")
    p.add_argument("--warm-steps", type=int, default=100, help="control steps walked before timing")
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--solver-iterations", type=int, nargs="*", default=[4, 2, 1])
    p.add_argument("--jacobian", nargs="*", default=["dense"], choices=["dense", "sparse"],
                   help="mjx.step with this mass-matrix layout too (same physics, same states)")
    a = p.parse_args(argv)
    if a.num_envs < 1 or a.warm_steps < 0 or a.repeats < 1:
        raise SystemExit("--num-envs and --repeats must be >= 1, --warm-steps >= 0")
    params, env_cfg, _, meta = load_policy(a.policy or f"data/policies/{a.mode}/seed0")
    push = dataclasses.replace(randomization.PUSH_TEST, force=(50.0, 300.0))
    pe = evaluate._env_for(meta["mode"], env_cfg, domain_rand=randomization.PUSH_TEST_DR, push=push,
                           command=(0.3, 0.0, 0.0))
    env, m = pe.env, pe.env.sys
    states = pe.reset(a.num_envs, 0)
    if a.warm_steps:
        (ps, info, obs, _), _ = pe.run(a.warm_steps, ())(params, states)
        states = states.replace(pipeline_state=ps, info=info, obs={**states.obs, "state": obs})
    d = jax.jit(jax.vmap(lambda x: mjx.forward(m, x)))(states.pipeline_state)  # every field filled in

    def vjit(f, model=m):
        return jax.jit(jax.vmap(lambda x: f(model, x)))

    stages = [
        ("kinematics", smooth.kinematics), ("com_pos", smooth.com_pos), ("camlight", smooth.camlight),
        ("tendon", smooth.tendon), ("crb", smooth.crb), ("factor_m", smooth.factor_m),
        ("collision", collision_driver.collision), ("make_constraint", constraint.make_constraint),
        ("transmission", smooth.transmission), ("sensor_pos", sensor.sensor_pos), ("com_vel", smooth.com_vel),
        ("passive", passive.passive), ("rne", smooth.rne), ("sensor_vel", sensor.sensor_vel),
        ("fwd_actuation", fwd.fwd_actuation), ("fwd_acceleration", fwd.fwd_acceleration),
        ("solve", solver.solve), ("sensor_acc", sensor.sensor_acc), ("euler", fwd.euler),
    ]
    base = _timer(vjit(lambda m_, x: x.replace(time=x.time + 1.0)), d, a.repeats)
    rows = [(name, _timer(vjit(f), d, a.repeats)) for name, f in stages]
    t_step = _timer(vjit(mjx.step), d, a.repeats)
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; {a.num_envs} envs; "
          f"{meta['mode']} policy after {a.warm_steps} control steps (push-test DR, 0.3 m/s); solver "
          f"{getattr(m.opt.solver, 'name', m.opt.solver)} with {m.opt.iterations} iterations, {m.opt.ls_iterations} line-search; "
          f"dtype {d.qpos.dtype}; {d._impl.efc_J.shape[-2]} constraint rows, nv {m.nv}")
    print(f"\n| stage of mjx.step (alone, {a.num_envs} envs) | ms per call | ms minus a do-nothing stage "
          f"({base:.2f} ms) | share of the stages' net sum |")
    print("|---|---|---|---|")
    net = {k: max(v - base, 0.0) for k, v in rows}
    total = sum(net.values()) or float("nan")
    for k, v in rows:
        print(f"| {k} | {v:.2f} | {net[k]:.2f} | {100 * net[k] / total:.0f} % |")
    print(f"| whole mjx.step (one program) | {t_step:.2f} | {t_step - base:.2f} | — |")

    print(f"\n| mjx.step, solver iteration cap | ms per physics step | {a.num_envs}-env ctrl steps/s "
          f"({go2.N_SUBSTEPS} substeps) |")
    print("|---|---|---|")
    for it in [int(m.opt.iterations)] + [i for i in a.solver_iterations if i != m.opt.iterations]:
        mi = m.replace(opt=m.opt.replace(iterations=it))
        t = _timer(vjit(mjx.step, mi), d, a.repeats)
        tag = " (the env's)" if it == m.opt.iterations else ""
        print(f"| {it}{tag} | {t:.2f} | {a.num_envs / (go2.N_SUBSTEPS * t / 1e3):,.0f} |")

    if a.jacobian:
        import mujoco

        print(f"\n| mjx.step, jacobian (matrix layout) | ms per physics step | {a.num_envs}-env ctrl steps/s "
              f"({go2.N_SUBSTEPS} substeps) |")
        print("|---|---|---|")
        layouts = {"dense": mujoco.mjtJacobian.mjJAC_DENSE, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}
        own = [k for k, v in layouts.items() if v == env.mj_model.opt.jacobian]
        for jac in own + [j for j in a.jacobian if j not in own]:
            mj = copy.copy(env.mj_model)
            mj.opt.jacobian = layouts[jac]
            mjac = mjx.put_model(mj)
            init = mjx.put_data(mj, mujoco.MjData(mj))
            # the same states, re-laid out: copy the state and let forward() rebuild M in this layout
            dj = jax.jit(jax.vmap(lambda x: mjx.forward(mjac, init.replace(
                qpos=x.qpos, qvel=x.qvel, ctrl=x.ctrl, act=x.act, xfrc_applied=x.xfrc_applied, time=x.time))))(d)
            t = _timer(vjit(mjx.step, mjac), dj, a.repeats)
            tag = " (the env's)" if jac in own else ""
            print(f"| {jac}{tag} | {t:.2f} | {a.num_envs / (go2.N_SUBSTEPS * t / 1e3):,.0f} |")

    pp = pe.params(params)
    step = jax.jit(jax.vmap(lambda s, act: env.step(s, act, pe.task)))
    ctrl = jax.jit(lambda s: step(s, ppo.policy_mean(pp, s.obs["state"])))
    phys = jax.jit(jax.vmap(lambda x: jax.lax.fori_loop(0, go2.N_SUBSTEPS, lambda _, y: mjx.step(m, y), x)))
    t_env, t_phys = _timer(ctrl, states, a.repeats), _timer(phys, states.pipeline_state, a.repeats)
    print(f"\n| one control step ({a.num_envs} envs) | ms | ctrl steps/s |")
    print("|---|---|---|")
    print(f"| env.step + policy (full env) | {t_env:.1f} | {a.num_envs / t_env * 1e3:,.0f} |")
    print(f"| {go2.N_SUBSTEPS} × mjx.step only | {t_phys:.1f} | {a.num_envs / t_phys * 1e3:,.0f} |")
    print(f"| env beside the physics | {t_env - t_phys:.1f} ({100 * (t_env - t_phys) / t_env:.0f} %) | — |")


if __name__ == "__main__":
    main()
