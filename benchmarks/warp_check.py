"""Is MJX's Warp physics (``EnvConfig.physics_impl="warp"``) the same physics as MJX's JAX implementation?

    python benchmarks/warp_check.py --envs 4096 --steps 500 --policy data/policies/PLS/seed0 --json out.json

Two checks of the training env (default EnvConfig: domain randomization, pushes, kicks and action delay on),
stepped under MJX's JAX implementation and under ``--against`` (``warp``, or ``dense``: JAX with the dense
Jacobian, the same physics up to float rounding, which also runs without a GPU):

1. **Trajectories**, ``--traj-envs`` envs for ``--traj-steps`` control steps (50 = the first second at 50 Hz):
   the same reset keys and the same action sequence in both (the policy's deterministic actions recorded in
   the JAX run, or fixed random actions), so any difference is the physics'. Passes iff every step's max
   |Δqpos| ≤ ``--tol-qpos`` and max |Δqvel| ≤ ``--tol-qvel`` (over envs and coordinates). JAX's own
   float-rounding scale (sparse against dense Jacobian) is printed beside it.
2. **Statistics**, ``--envs`` envs for ``--steps`` control steps, each implementation closed-loop on its
   own (the policy acts on what its physics shows it; without ``--policy``, the same fixed random actions):
   per env the mean base height, forward body velocity, velocity-tracking error, foot-contact share and
   per-step reward, and the number of falls (terminations). The envs share their keys between the two
   runs, so the test is paired: a statistic is **the same** iff the 95 % Student-t interval of the mean
   per-env difference (against − jax) lies within ± ``--margin`` × the per-env standard deviation (pooled
   over both; equivalence at a negligible effect size, 0.1 sd by default). Both checks pass: "statistically the same".

Prints both tables (markdown) and, with ``--json``, writes every number.
"""
from __future__ import annotations

import argparse
import json
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

#: per-env statistics of check 2: name -> how a step contributes (mean over the horizon, or count)
STATS = ("base_height", "forward_velocity", "vel_error", "foot_contact", "reward", "falls")


def env_for(impl: str, n: int, mode: str = "PLS"):
    """The training env of ``mode`` under MJX implementation ``impl`` (``jax``, ``dense`` or ``warp``), for
    ``n`` envs in one program."""
    from vs_paper.env import EnvConfig, make_env

    if impl == "warp":
        return make_env(mode, EnvConfig(physics_impl="warp"), worlds=n)
    if impl not in ("jax", "dense"):
        raise ValueError(f"impl={impl!r}: want jax, dense or warp")
    return make_env(mode, EnvConfig(jacobian="dense") if impl == "dense" else EnvConfig())


def make_actor(policy: str | None, env):
    """``act(obs [n, obs], key) -> actions [n, A]``: the policy's deterministic actions (``policy``: a policy
    folder), else U(−0.5, 0.5) random actions from ``key`` (the same sequence for every implementation)."""
    from vs_paper import checkpoint, ppo

    if policy is None:
        return lambda obs, key: jax.random.uniform(key, (obs.shape[0], env.action_size), minval=-0.5, maxval=0.5)
    params, _, _, _ = checkpoint.load_policy(policy, env)
    return lambda obs, key: ppo.policy_mean(params, obs)


def record_actions(env, keys, act, steps: int, key):
    """``(actions [steps, n, A], qpos [steps, n, 19], qvel [steps, n, 18])`` of the actor closed-loop on
    ``env`` from resets with ``keys`` (the states after each action)."""
    def one(s, k):
        a = act(s.obs["state"], k)
        s = jax.vmap(env.step)(s, a)
        return s, (a, s.pipeline_state.qpos, s.pipeline_state.qvel)

    run = jax.jit(lambda ks: jax.lax.scan(one, jax.vmap(env.reset)(ks), jax.random.split(key, steps))[1])
    actions, q, v = run(keys)
    return actions, np.asarray(q), np.asarray(v)


def trajectory(env, keys, actions):
    """``(qpos [T, n, 19], qvel [T, n, 18])`` after each of the given actions ``[T, n, A]``, open loop."""
    def one(s, a):
        s = jax.vmap(env.step)(s, a)
        return s, (s.pipeline_state.qpos, s.pipeline_state.qvel)

    run = jax.jit(lambda ks, acts: jax.lax.scan(one, jax.vmap(env.reset)(ks), acts)[1])
    q, v = run(keys, actions)
    return np.asarray(q), np.asarray(v)


def rollout_stats(env, keys, act, steps: int, key) -> dict:
    """Per-env statistics (:data:`STATS`, and the per-step mean of each weighted reward term as
    ``reward/<term>``, each ``[n]``) of ``steps`` closed-loop control steps."""
    terms = tuple(k for k in jax.eval_shape(jax.vmap(env.reset), keys).metrics if k.startswith("reward/"))
    names = STATS + terms

    def one(carry, k):
        s, acc = carry
        s = jax.vmap(env.step)(s, act(s.obs["state"], k))
        v_body = jax.vmap(env.body_velocity)(s.pipeline_state)
        add = {"base_height": s.pipeline_state.qpos[:, 2], "forward_velocity": v_body[:, 0],
               "vel_error": s.metrics["vel_error"], "foot_contact": jnp.mean(s.info["contact"], axis=-1),
               "reward": s.reward, "falls": s.metrics["terminated"]}  # summed: an env's fall count
        add.update({t: s.metrics[t] for t in terms})
        return (s, {n: acc[n] + add[n] for n in names}), None

    n = keys.shape[0]
    zero = {name: jnp.zeros(n) for name in names}
    run = jax.jit(lambda ks: jax.lax.scan(one, (jax.vmap(env.reset)(ks), zero), jax.random.split(key, steps))[0][1])
    acc = {k: np.asarray(v, np.float64) for k, v in run(keys).items()}
    return {k: (v if k == "falls" else v / steps) for k, v in acc.items()}


def equivalence(a, b, margin: float) -> dict:
    """Paired equivalence of per-env values ``a`` (JAX) and ``b`` (the other implementation, the same envs):
    the 95 % t-interval of mean(b − a) within ± ``margin`` × the pooled sd (of ``a`` and ``b`` together:
    symmetric, and > 0 for a count that only one of them ever has, e.g. a fall)."""
    from vs_paper.stats import t_interval

    a, b = np.asarray(a, float), np.asarray(b, float)
    d, lo, hi = t_interval(b - a)
    if not (math.isfinite(lo) and math.isfinite(hi)):  # one env: the interval is the difference itself
        lo = hi = d
    sd = float(np.std(np.concatenate([a, b]), ddof=1))
    bound = margin * sd
    return {"mean_jax": float(a.mean()), "mean_other": float(b.mean()), "sd_pooled": sd, "diff": d, "ci_low": lo,
            "ci_high": hi, "bound": bound, "same": bool(-bound <= lo and hi <= bound)}


def trajectory_check(against: str, a, act) -> dict:
    """Check 1: max |Δqpos|, |Δqvel| per step between JAX and ``against`` (and JAX sparse against dense)."""
    keys = jax.random.split(jax.random.PRNGKey(a.seed), a.traj_envs)
    base = env_for("jax", a.traj_envs)
    actions, *ref = record_actions(base, keys, act(base), a.traj_steps, jax.random.PRNGKey(a.seed + 1))
    # JAX replaying its own recorded actions is the recorded run: only the others step again
    runs = {impl: trajectory(env_for(impl, a.traj_envs), keys, actions) for impl in dict.fromkeys(("dense", against))}
    dev = {impl: [np.abs(runs[impl][i] - ref[i]).max(axis=(1, 2)) for i in (0, 1)] for impl in runs}
    q, v = dev[against]
    return {"steps": a.traj_steps, "envs": a.traj_envs, "qpos": q.tolist(), "qvel": v.tolist(),
            "dense_qpos": dev["dense"][0].tolist(), "dense_qvel": dev["dense"][1].tolist(),
            "tol_qpos": a.tol_qpos, "tol_qvel": a.tol_qvel,
            "passed": bool(q.max() <= a.tol_qpos and v.max() <= a.tol_qvel and np.isfinite(q).all() and np.isfinite(v).all())}


def stats_check(against: str, a, act) -> dict:
    """Check 2: the per-env statistics under JAX and ``against``, and their paired equivalence."""
    keys = jax.random.split(jax.random.PRNGKey(a.seed + 2), a.envs)
    akey = jax.random.PRNGKey(a.seed + 3)
    per, wall = {}, {}
    for impl in ("jax", against):
        env = env_for(impl, a.envs)
        t = time.perf_counter()
        per[impl] = rollout_stats(env, keys, act(env), a.steps, akey)
        wall[impl] = time.perf_counter() - t
    rows = {s: equivalence(per["jax"][s], per[against][s], a.margin) for s in STATS}
    # each reward term the same way: where the reward differs, which term (not part of the verdict)
    terms = {t: equivalence(per["jax"][t], per[against][t], a.margin) for t in per["jax"] if t.startswith("reward/")}
    return {"envs": a.envs, "steps": a.steps, "margin_sd": a.margin, "rows": rows, "term_rows": terms, "wall_s": wall,
            "passed": all(r["same"] for r in rows.values())}


def print_tables(res: dict) -> None:
    t, s, other = res["trajectory"], res["statistics"], res["against"]
    print(f"\n1. trajectories: {t['envs']} envs, the same keys and actions, {t['steps']} control steps "
          f"(JAX against {other}; JAX sparse against dense = float rounding)")
    print("| after step | max abs dqpos | max abs dqvel | dense: dqpos | dense: dqvel |\n|---|---|---|---|---|")
    for i in sorted({0, 9, 24, t["steps"] - 1} & set(range(t["steps"]))):
        print(f"| {i + 1} | {t['qpos'][i]:.2e} | {t['qvel'][i]:.2e} | {t['dense_qpos'][i]:.2e} | {t['dense_qvel'][i]:.2e} |")
    print(f"trajectories {'PASS' if t['passed'] else 'FAIL'}: max over the steps {max(t['qpos']):.2e} (tolerance "
          f"{t['tol_qpos']:g}) and {max(t['qvel']):.2e} (tolerance {t['tol_qvel']:g})")
    print(f"\n2. statistics: {s['envs']} envs x {s['steps']} control steps, each closed loop; same iff the 95 % "
          f"interval of the paired mean difference lies within +-{s['margin_sd']:g} pooled sd of the per-env values")
    print(f"| per env | JAX mean | {other} mean | pooled sd | difference [95 % interval] | bound | same |\n"
          "|---|---|---|---|---|---|---|")
    for name, r in s["rows"].items():
        print(f"| {name} | {r['mean_jax']:.4f} | {r['mean_other']:.4f} | {r['sd_pooled']:.4f} | {r['diff']:+.4f} "
              f"[{r['ci_low']:+.4f}, {r['ci_high']:+.4f}] | {r['bound']:.4f} | {'yes' if r['same'] else 'NO'} |")
    print(f"statistics {'PASS' if s['passed'] else 'FAIL'}; rollout wall [s, compile included]: "
          + ", ".join(f"{k} {v:.1f}" for k, v in s["wall_s"].items()))
    apart = {t: r for t, r in s["term_rows"].items() if not r["same"]}
    print(f"reward terms (per-step means, the same test; not part of the verdict): {len(s['term_rows']) - len(apart)} "
          f"of {len(s['term_rows'])} the same" + (", apart:" if apart else ""))
    for t, r in apart.items():
        print(f"  {t}: JAX {r['mean_jax']:+.6f}, {other} {r['mean_other']:+.6f}, difference {r['diff']:+.6f} "
              f"[{r['ci_low']:+.6f}, {r['ci_high']:+.6f}], bound {r['bound']:.6f}")
    print(f"\nsame physics ({other} against jax): {'YES' if res['same'] else 'NO'}")


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--against", default="warp", choices=["warp", "dense"], help="the implementation checked against JAX")
    p.add_argument("--policy", default=None, help="policy folder acting in both (default: fixed random actions)")
    p.add_argument("--traj-envs", type=int, default=16)
    p.add_argument("--traj-steps", type=int, default=50, help="control steps of check 1 (50 = 1 s)")
    p.add_argument("--tol-qpos", type=float, default=1e-3, help="[m, rad] check 1's bound on max |dqpos|")
    p.add_argument("--tol-qvel", type=float, default=1e-1, help="[m/s, rad/s] check 1's bound on max |dqvel|")
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=500, help="control steps of check 2 (500 = 10 s)")
    p.add_argument("--margin", type=float, default=0.1, help="check 2's equivalence margin [pooled per-env sd]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="write every number here")
    a = p.parse_args(argv)
    for name in ("traj_envs", "traj_steps", "envs", "steps"):
        if getattr(a, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')}={getattr(a, name)}: want >= 1")
    def act(env):  # each env: a policy is checked against its sizes
        return make_actor(a.policy, env)

    dev = jax.devices()[0]
    res = {"device": getattr(dev, "device_kind", dev.platform), "jax": jax.__version__, "against": a.against,
           "policy": a.policy}
    res["trajectory"] = trajectory_check(a.against, a, act)
    res["statistics"] = stats_check(a.against, a, act)
    res["same"] = res["trajectory"]["passed"] and res["statistics"]["passed"]
    print(f"device: {res['device']}; jax {res['jax']}; policy: {a.policy or 'fixed random actions'}")
    print_tables(res)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return res


if __name__ == "__main__":
    main()
