"""Where one control step of the env spends its time: ``mjx.step`` variants against MuJoCo Menagerie's Go2,
MJX's pipeline stages, the solver's iterations, and what the env adds beside the physics. One process,
one device, mid-walk states of a committed policy.

    python benchmarks/env_profile.py --num-envs 4096 [--menagerie-go2 FOLDER] [--tables variants control ...]

The states are those of the push-test protocol (narrow DR, 0.3 m/s) after ``--warm-steps`` control steps of
the policy (MJX, the training physics), so contacts and solver work are those of walking, not of a robot
standing still. Prints markdown tables, each as soon as it is measured (``--tables``, in this order):

1. ``variants``: ``mjx.step`` of our training model with the MJCF's sparse mass matrix, dense and
   MJX's auto choice; with one model for the batch ("shared") and with per-env randomized fields
   ("batched": training's DR ranges through ``randomization.apply_model_params``, as ``env.step``
   does); with menagerie's solver options (``--menagerie-go2``: read from its ``<option>``); and
   menagerie's Go2 MJX model itself, as shipped and with only its feet colliding (as ours), on our
   states carried over by joint name (``menagerie_go2.py``; its meshes are not loaded);
2. ``control``: one env control step (policy, PD law, DR, delay, pushes, observations, ``go2.N_SUBSTEPS``
   physics substeps) against those substeps alone;
3. ``solver``: ``mjx.step`` with the solver's iteration cap lowered (``--solver-iterations``; the env's
   own setting first);
4. ``stages``: each stage of ``mjx.step`` jitted on its own over the batch (ms per call), and the same
   minus a do-nothing stage's time (the cost of moving the batch's ``Data`` in and out of a jitted call).

Every timing is the median of ``--repeats`` calls after a compiling one, on one batch of states.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

TABLES = ("variants", "control", "solver", "stages")


def _timer(fn, x, repeats: int) -> float:
    """Median wall time of ``repeats`` calls, each waited for, after one warm-up (compiling) call [ms]:
    the median, so that a call slowed by something else on the machine does not move the figure."""
    import jax

    jax.block_until_ready(fn(*x) if isinstance(x, tuple) else fn(x))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*x) if isinstance(x, tuple) else fn(x))
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def _states(mj, qpos, qvel, ctrl, settle: int = 0):
    """``(mjx.Model, Data [B])`` of ``mj`` at these states (``mjx.forward`` fills every field), after
    ``settle`` physics steps at constant ``ctrl``."""
    import jax
    import mujoco
    from mujoco import mjx

    mx = mjx.put_model(mj)
    init = mjx.put_data(mj, mujoco.MjData(mj))
    d = jax.jit(jax.vmap(lambda q, v, c: mjx.forward(mx, init.replace(qpos=q, qvel=v, ctrl=c))))(qpos, qvel, ctrl)
    if settle:
        d = jax.jit(jax.vmap(lambda x: jax.lax.fori_loop(0, settle, lambda _, y: mjx.step(mx, y), x)))(d)
    return mx, d


def variant_rows(own: str, solver: dict | None) -> list[tuple]:
    """The variants table's rows: (name for ``--variants``, label, mass matrix, solver options or None,
    batched model fields); menagerie's only with its ``solver`` options read (``--menagerie-go2``)."""
    rows = [("mjcf", "ours (training model)", own, None, False), ("dense", "ours", "dense", None, False),
            ("auto", "ours", "auto", None, False), ("mjcf-dr", "ours", own, None, True),
            ("dense-dr", "ours", "dense", None, True), ("auto-dr", "ours", "auto", None, True)]
    if solver:
        tag = "ours + menagerie's solver options"
        rows += [("msolver", tag, own, solver, False), ("msolver-auto", tag, "auto", solver, False),
                 ("msolver-auto-dr", tag, "auto", solver, True),
                 ("menagerie", "menagerie Go2 MJX (as shipped)", None, None, False),
                 ("menagerie-feet", "menagerie Go2 MJX, feet-only contacts", None, None, False)]
    return rows


VARIANTS = tuple(r[0] for r in variant_rows("sparse", {"iterations": 1}))
MENAGERIE_VARIANTS = VARIANTS[len(variant_rows("sparse", None)):]


def variants(env, d, a, out=print):
    """Table 1 (see the module doc): one row per ``mjx.step`` variant, printed as measured."""
    import jax
    import mujoco
    from mujoco import mjx
    from mujoco.mjx._src import support

    from vs_paper import go2, randomization

    layouts = {"sparse": mujoco.mjtJacobian.mjJAC_SPARSE, "dense": mujoco.mjtJacobian.mjJAC_DENSE,
               "auto": mujoco.mjtJacobian.mjJAC_AUTO}
    names = {v: k for k, v in layouts.items()}
    n = a.num_envs
    # training's per-env model fields: training DR ranges, one draw per env
    dr_cfg = randomization.DomainRandConfig()
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    dr = jax.vmap(lambda k: randomization.sample_model_params(k, dr_cfg, env._nominal))(keys)
    qpos, qvel, ctrl = np.asarray(d.qpos), np.asarray(d.qvel), np.asarray(d.ctrl)

    menagerie = solver = None
    if a.menagerie_go2:
        sys.path.insert(0, str(Path(__file__).parent))
        import menagerie_go2

        menagerie = menagerie_go2
        solver = menagerie.solver_options(menagerie.load(a.menagerie_go2))

    ours = env.mj_model
    own = names[int(ours.opt.jacobian)]
    rows = [r for r in variant_rows(own, solver) if a.variants is None or r[0] in a.variants]
    out(f"\n| mjx.step variant ({n} envs) | mass matrix | solver (iterations, ls) | model fields | constraint rows | "
        f"ms per physics step | physics steps/s | × the first row |")
    out("|---|---|---|---|---|---|---|---|")
    cache, first = {}, None
    for _, label, jac, opts, batched in rows:
        try:
            if label.startswith("menagerie"):
                mj = menagerie.load(a.menagerie_go2, feet_only="feet-only" in label)
                q, v, c = menagerie.map_state(ours, mj, qpos, qvel)
                mx, dd = _states(mj, q, v, c, settle=a.settle)
                jac = names[int(mj.opt.jacobian)]
            else:
                mj = copy.copy(ours)
                mj.opt.jacobian = layouts[jac]
                if opts:
                    mj = menagerie.with_options(mj, opts)
                key = (jac, repr(opts))
                if key not in cache:
                    cache[key] = _states(mj, qpos, qvel, ctrl)
                mx, dd = cache[key]
            if batched:
                def apply(p, x, mx=mx):
                    return mjx.step(
                    randomization.apply_model_params(mx, p, dr_cfg, env._trunk, env._hips), x)
                t = _timer(jax.jit(jax.vmap(apply)), (dr, dd), a.repeats)
            else:
                t = _timer(jax.jit(jax.vmap(lambda x, mx=mx: mjx.step(mx, x))), dd, a.repeats)
        except Exception as e:  # noqa: BLE001 - an unsupported variant is a row that says so
            out(f"| {label} | {jac} | — | {'batched' if batched else 'shared'} | — | failed: {type(e).__name__}: "
                f"{str(e)[:120]} | — | — |")
            continue
        first = first or t
        solver_s = f"{mj.opt.iterations}, {mj.opt.ls_iterations}"
        jac_s = jac if jac != "auto" else f"auto ({'sparse' if support.is_sparse(mx) else 'dense'} here)"
        out(f"| {label} | {jac_s} | {solver_s} | {'batched (DR)' if batched else 'shared'} | "
            f"{dd._impl.efc_J.shape[-2]} | {t:.2f} | {n / (t / 1e3):,.0f} | {t / first:.2f} |")
    out(f"(physics steps/s = envs / ms per step; our control step is {go2.N_SUBSTEPS} of them. Menagerie's rows run "
        f"its own options and timestep ({'see its <option>' if solver is None else solver}) on our states carried "
        f"over by joint name, after {a.settle} settling steps.)")


def main(argv=None):
    import jax
    from mujoco import mjx
    from mujoco.mjx._src import collision_driver, constraint, passive, sensor, smooth, solver
    from mujoco.mjx._src import forward as fwd

    from vs_paper import evaluate, go2, ppo, randomization
    from vs_paper.checkpoint import load_policy, read_settings

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--num-envs", type=int, default=1000)
    p.add_argument("--mode", default="PLS")
    p.add_argument("--policy", default=None, help="policy folder (default data/policies/<mode>/seed0)")
    p.add_argument("--warm-steps", type=int, default=100, help="control steps walked before timing")
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--tables", nargs="+", default=list(TABLES), choices=TABLES, help="which tables, in this order")
    p.add_argument("--solver-iterations", type=int, nargs="*", default=[4, 2, 1])
    p.add_argument("--menagerie-go2", default=None, metavar="FOLDER",
                   help="menagerie's unitree_go2 folder (scene_mjx.xml and go2_mjx.xml; meshes not needed): adds "
                        "its solver options on our model and its Go2 MJX model to the variants table")
    p.add_argument("--settle", type=int, default=10, help="physics steps of menagerie's model before timing it")
    p.add_argument("--variants", nargs="+", default=None, choices=VARIANTS,
                   help="rows of the variants table (default all; menagerie's need --menagerie-go2)")
    a = p.parse_args(argv)
    if a.num_envs < 1 or a.warm_steps < 0 or a.repeats < 1 or a.settle < 0:
        raise SystemExit("--num-envs and --repeats must be >= 1, --warm-steps and --settle >= 0")
    if a.menagerie_go2:
        sys.path.insert(0, str(Path(__file__).parent))
        from menagerie_go2 import check_folder

        check_folder(a.menagerie_go2)  # before any compiling
    elif set(a.variants or ()) & set(MENAGERIE_VARIANTS):
        raise SystemExit(f"--variants {' '.join(MENAGERIE_VARIANTS)} need --menagerie-go2 FOLDER")
    folder = a.policy or f"data/policies/{a.mode}/seed0"
    params, env_cfg, _, meta = load_policy(folder)
    push = dataclasses.replace(randomization.PUSH_TEST, force=(50.0, 300.0))
    pe = evaluate._env_for(read_settings(folder), env_cfg, "mjx", domain_rand=randomization.PUSH_TEST_DR, push=push,
                           command=(0.3, 0.0, 0.0))
    env, m = pe.env, pe.env.sys
    states = pe.reset(a.num_envs, 0)
    if a.warm_steps:
        (ps, info, obs, _), _ = pe.run(a.warm_steps, ())(params, states)
        states = states.replace(pipeline_state=ps, info=info, obs={**states.obs, "state": obs})
    d = states.pipeline_state
    if {"solver", "stages"} & set(a.tables):
        d = jax.jit(jax.vmap(lambda x: mjx.forward(m, x)))(d)  # every field filled in
    def out(s):  # a time limit keeps what was printed
        return print(s, flush=True)
    dev = jax.devices()[0]
    out(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; {a.num_envs} envs; "
        f"{meta['mode']} policy after {a.warm_steps} control steps (push-test DR, 0.3 m/s); solver "
        f"{getattr(m.opt.solver, 'name', m.opt.solver)} with {m.opt.iterations} iterations, {m.opt.ls_iterations} line-search; "
        f"dtype {d.qpos.dtype}; {d._impl.efc_J.shape[-2]} constraint rows, nv {m.nv}")

    def vjit(f, model=m):
        return jax.jit(jax.vmap(lambda x: f(model, x)))

    for table in a.tables:
        if table == "variants":
            variants(env, d, a, out)
        elif table == "control":
            pp = pe.params(params)
            step = jax.jit(jax.vmap(lambda s, act: env.step(s, act, pe.task)))
            ctrl = jax.jit(lambda s: step(s, ppo.policy_mean(pp, s.obs["state"])))
            phys = jax.jit(jax.vmap(lambda x: jax.lax.fori_loop(0, go2.N_SUBSTEPS, lambda _, y: mjx.step(m, y), x)))
            t_env, t_phys = _timer(ctrl, states, a.repeats), _timer(phys, states.pipeline_state, a.repeats)
            out(f"\n| one control step ({a.num_envs} envs) | ms | ctrl steps/s |")
            out("|---|---|---|")
            out(f"| env.step + policy (full env) | {t_env:.1f} | {a.num_envs / t_env * 1e3:,.0f} |")
            out(f"| {go2.N_SUBSTEPS} × mjx.step only | {t_phys:.1f} | {a.num_envs / t_phys * 1e3:,.0f} |")
            out(f"| env beside the physics | {t_env - t_phys:.1f} ({100 * (t_env - t_phys) / t_env:.0f} %) | — |")
        elif table == "solver":
            out(f"\n| mjx.step, solver iteration cap | ms per physics step | {a.num_envs}-env ctrl steps/s "
                f"({go2.N_SUBSTEPS} substeps) |")
            out("|---|---|---|")
            for it in [int(m.opt.iterations)] + [i for i in a.solver_iterations if i != m.opt.iterations]:
                mi = m.replace(opt=m.opt.replace(iterations=it))
                t = _timer(vjit(mjx.step, mi), d, a.repeats)
                tag = " (the env's)" if it == m.opt.iterations else ""
                out(f"| {it}{tag} | {t:.2f} | {a.num_envs / (go2.N_SUBSTEPS * t / 1e3):,.0f} |")
        elif table == "stages":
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
            out(f"\n| stage of mjx.step (alone, {a.num_envs} envs) | ms per call | ms minus a do-nothing stage "
                f"({base:.2f} ms) | share of the stages' net sum |")
            out("|---|---|---|---|")
            net = {k: max(v - base, 0.0) for k, v in rows}
            total = sum(net.values()) or float("nan")
            for k, v in rows:
                out(f"| {k} | {v:.2f} | {net[k]:.2f} | {100 * net[k] / total:.0f} % |")
            out(f"| whole mjx.step (one program) | {t_step:.2f} | {t_step - base:.2f} | — |")


if __name__ == "__main__":
    main()
