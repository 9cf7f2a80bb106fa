"""PPO training of one policy, and the command line ``python -m vs_paper.train`` (docs/model.md §9).

``train(mode, ...)`` trains one stiffness mode and writes a policy folder into ``out_dir`` (the format:
:mod:`vs_paper.checkpoint`), with a checkpoint every ``checkpoint_every`` iterations;
:func:`vs_paper.many.train_many` (``--policies``) trains several side by side in one program. Both hand
the loop (resets, checkpoints, time budget, signals, ``on_iteration``) to :func:`vs_paper.loop.drive`.

``resume=True`` continues from the newest checkpoint in ``out_dir`` (envs restart from a full reset,
as the authors' loop does after every evaluation; :mod:`vs_paper.resume`).

Layering: the top of the training modules; it imports run_config, iteration, resume and many, none of them it.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import checkpoint, config, loop, metrics, paper, ppo
from vs_paper.config import SMOKE, TrainConfig  # noqa: F401  (their home is config.py)
from vs_paper.env import EnvConfig, make_env
from vs_paper.iteration import TrainResult, TrainState, env_steps_counter, make_iteration, make_optimizer, metrics_row
from vs_paper.many import train_many
from vs_paper.policies import policy_spec
from vs_paper.resume import ConfigMismatchError, resume_base, start_state
from vs_paper.run_config import configs_from


def _shard(tree, n_dev: int):
    if n_dev <= 1:
        return tree
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()[:n_dev]), ("envs",))
    batch = NamedSharding(mesh, PartitionSpec("envs"))
    return jax.device_put(tree, batch)


def train(mode, env_config: EnvConfig | None = None, train_config: TrainConfig | None = None,
          out_dir: str | os.PathLike | None = None, resume: bool = False, progress: bool = True,
          env: Any = None, on_iteration: Callable[[int, Any], bool] | None = None,
          override: Sequence[str] = ()) -> TrainResult:
    """Train ``mode`` with PPO. ``env`` may be any env with the same interface (tests use a toy env).

    ``resume=True`` continues the run in ``out_dir`` with its saved configs: a config given now that
    differs from them is a ValueError naming the fields, except the :data:`vs_paper.resume.RUN_CONTROL` ones and those
    named in ``override`` (dotted names as ``--set``), which meta.json records (``resume_overrides``).
    SIGTERM or SIGINT checkpoints after the current iteration and returns, as the time budget does.

    ``on_iteration(it, params)``, if given, runs after every iteration (``it`` counted across resumes,
    ``params`` the current ones); returning True stops the run there, with a checkpoint as for the time
    budget. Its own wall time counts in the metrics' ``wall_s``, not in the next ``steps_per_s``."""
    cfg = (train_config or TrainConfig()).check()
    env_config = env_config or EnvConfig()
    mode_spec, mode = mode, getattr(mode, "name", mode)  # a StiffnessMode object or a registered name
    env = env or make_env(mode_spec, env_config)
    n_dev = len(jax.devices()) if cfg.devices == 0 else cfg.devices
    if n_dev > len(jax.devices()):
        raise ValueError(f"devices={cfg.devices} but only {len(jax.devices())} are visible")
    if cfg.num_envs % n_dev:
        raise ValueError(f"num_envs={cfg.num_envs} must divide evenly over {n_dev} devices")
    out = Path(out_dir) if out_dir is not None else None
    tx = make_optimizer(cfg)
    key = jax.random.PRNGKey(cfg.seed)
    key, k_init = jax.random.split(key)
    obs_size = env.observation_size["state"][0]
    priv_size = env.observation_size["privileged_state"][0]
    params = ppo.init_params(k_init, obs_size, priv_size, env.action_size, cfg.hidden, cfg.n_blocks, cfg.init_std,
                             cfg.actor_out_scale)
    params, opt_state, lr, key, start_it, rows, overrides = start_state(out, params, tx, cfg, key, resume,
                                                                        env_config, override)
    steps_at = env_steps_counter(cfg, start_it, rows)
    task = getattr(env, "task", None)

    iteration = jax.jit(make_iteration(env, cfg, tx), donate_argnums=(3,))
    reset_fn = jax.jit(jax.vmap(env.reset) if task is None else jax.vmap(lambda k: env.reset(k, task)))

    key = jax.random.fold_in(key, start_it)  # a resumed run draws new noise

    def reset(s: TrainState) -> TrainState:
        key, k_reset = jax.random.split(s.key)
        return s._replace(key=key, env_state=_shard(reset_fn(jax.random.split(k_reset, cfg.num_envs)), n_dev),
                          ep=(jnp.zeros(cfg.num_envs), jnp.zeros(cfg.num_envs)))

    def iterate(s: TrainState):
        key, k_it = jax.random.split(s.key)
        params, opt_state, lr, env_state, ep, m = iteration(s.params, s.opt_state, s.lr, s.env_state, s.ep, k_it, task)
        return TrainState(params, opt_state, lr, env_state, ep, key), m

    def record(it, m, wall_s, dt):
        m = metrics_row({k: float(v) for k, v in m.items()}, it, cfg, wall_s, dt, mode, steps_at(it))
        rows.append(m)
        if out is not None:
            metrics.append_metrics(out, m, first=(len(rows) == 1))
        return dict(steps=f"{m['env_steps']/1e6:.1f}M", sps=f"{m['steps_per_s']/1e3:.0f}k",
                    ep_rew=f"{m['episode_return']:.2f}", ep_len=f"{m['episode_length']:.0f}",
                    vel_err=f"{m['vel_error']:.2f}")

    def save(it, s: TrainState):
        # the env's StiffnessMode: meta.json records its definition, registered or not
        checkpoint.save_checkpoint(out, it, s.params, s.opt_state, s.lr, s.key, cfg, getattr(env, "mode", mode_spec),
                                   env, extra={"resume_overrides": overrides} if overrides else None,
                                   env_steps=steps_at(it))

    s, it, wall = loop.drive(TrainState(params, opt_state, lr, None, None, key), start_it, cfg, iterate, record, reset,
                             save=save if out is not None else None,
                             on_iteration=None if on_iteration is None else lambda it, s: on_iteration(it, s.params),
                             progress=f"train {mode}" if progress else None)
    return TrainResult(params=s.params, metrics=rows, out_dir=out, iterations=it, env_steps=steps_at(it),
                       wall_s=wall)


def main(argv=None) -> None:
    """``python -m vs_paper.train --mode PLS --out data/policies/PLS/seed0 [--resume] [--time-budget 300]``
    or, several policies in one program: ``--policies P20 PLS PLS_blind --out-root data/policies``.
    ``--set FIELD=VALUE`` (repeatable) sets any TrainConfig or EnvConfig field, e.g. ``--set learning_rate=3e-4
    --set domain_rand.enabled=false --set reward_weights.power=-1e-4``; the other flags are shorthands.
    ``--resume`` keeps the run's saved configs: a shorthand flag that contradicts them is an error; a
    ``--set`` changes the field on purpose, and meta.json records it. ``--iterations``, ``--time-budget``,
    ``--checkpoint-every`` and ``--devices`` may always change."""
    import argparse

    from vs_paper.stiffness import MODES

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--mode", choices=sorted(MODES))
    p.add_argument("--out")
    p.add_argument("--policies", nargs="+", help=f"train these side by side, e.g. {' '.join(paper.POLICIES)}")
    p.add_argument("--out-root", default="data/policies", help="with --policies: <root>/<name>/seed<N>/")
    # shorthands for --set (None: the TrainConfig / EnvConfig default)
    short = {"unroll_length": int, "checkpoint_every": int, "seed": int, "num_iterations": int, "num_envs": int,
             "num_minibatches": int, "init_std": float, "time_budget_s": float, "devices": int}
    flags = {"num_iterations": "--iterations", "num_minibatches": "--minibatches", "time_budget_s": "--time-budget"}
    for field, typ in short.items():
        p.add_argument(flags.get(field, "--" + field.replace("_", "-")), dest=field, type=typ, default=None,
                       help=f"= --set {field}=VALUE (default {getattr(TrainConfig, field)})")
    p.add_argument("--blind", action="store_true", help="zero the base linear velocity observation")
    p.add_argument("--no-dr", action="store_true", help="train without domain randomization")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="any TrainConfig / EnvConfig field, nested ones dotted (domain_rand.enabled=false)")
    p.add_argument("--seeds", type=int, nargs="+", help="with --policies: every policy once per seed, in one program")
    p.add_argument("--arm", dest="arms", nargs="+", action="append", metavar=("NAME", "FIELD=VALUE"),
                   help="with --policies: also train every policy under the arm NAME with these overrides (repeat "
                        "for more arms; a bare NAME is the run's own config), into <out-root>/NAME/<policy>/seed<N>/, "
                        "e.g. --arm control --arm A reward_params.kp_limit_units=nm_per_rad")
    p.add_argument("--arm-policies", dest="arm_policies", nargs="+", action="append", metavar=("NAME", "POLICY"),
                   help="with --arm: the arm NAME trains only these of --policies (repeat per arm; an arm not "
                        "named trains every policy), e.g. --arm-policies A PLS IJS")
    p.add_argument("--resume", action="store_true")
    a = p.parse_args(argv)
    if a.seeds is not None and a.policies is None:
        p.error("--seeds needs --policies (one policy, one seed: --seed)")
    arms = None
    if a.arms:
        if a.policies is None:
            p.error("--arm needs --policies")
        arms = {}
        for name, *items in a.arms:
            if name in arms:
                p.error(f"--arm {name} given twice")
            arms[name] = {}
            for item in items:
                key, eq, value = item.partition("=")
                if not eq:
                    p.error(f"--arm {name} {item!r}: write FIELD=VALUE")
                arms[name][key.strip()] = config.parse_value(value)
    arm_policies = None
    if a.arm_policies:
        if not arms:
            p.error("--arm-policies needs --arm")
        arm_policies = {}
        for name, *pols in a.arm_policies:
            if name in arm_policies or name not in arms:
                p.error(f"--arm-policies {name}: name each arm of --arm once ({', '.join(arms)})")
            if not pols:
                p.error(f"--arm-policies {name}: name the policies it trains")
            arm_policies[name] = pols
    if a.seeds is not None and a.seed is not None:
        p.error("give --seed or --seeds, not both")
    if (a.policies is None) == (a.mode is None) or (a.mode is not None and a.out is None):
        p.error("give either --mode and --out (one policy) or --policies (several side by side)")
    over = {f: getattr(a, f) for f in short}
    if a.blind:
        over["blind"] = True
    if a.no_dr:
        over["domain_rand.enabled"] = False
    for item in a.overrides:
        key, eq, value = item.partition("=")
        if not eq:
            p.error(f"--set {item!r}: write FIELD=VALUE")
        over[key.strip()] = config.parse_value(value)
    base = {}
    if a.resume:  # what is not given now is the saved run's, not the default
        try:
            base = resume_base(a, arms)
        except ValueError as e:
            p.error(str(e))
    set_names = [item.partition("=")[0].strip() for item in a.overrides]
    try:
        env_cfg, cfg = configs_from(over, **base)
        cfg.check()
    except (TypeError, ValueError) as e:
        p.error(str(e))
    if a.policies:
        if env_cfg.blind:
            p.error("with --policies, name blind policies <MODE>_blind instead of --blind")
        for name in a.policies:
            try:
                policy_spec(name)
            except ValueError as e:
                p.error(f"--policies {name}: {e}")
        try:
            results = train_many(a.policies, env_cfg, cfg, a.out_root, resume=a.resume, seeds=a.seeds, arms=arms,
                                 override=set_names, arm_policies=arm_policies)
        except (ValueError, FileExistsError) as e:
            p.error(str(e))
        for name, r in results.items():
            last = r.metrics[-1] if r.metrics else {}
            name = name if isinstance(name, str) else "/".join(f"seed{x}" if isinstance(x, int) else x for x in name)
            print(f"done {name}: {r.iterations} it, {r.env_steps/1e6:.1f} M steps, {r.wall_s:.0f} s, "
                  f"vel_error {float(last.get('vel_error', float('nan'))):.3f}")
        return
    try:
        r = train(a.mode, env_cfg, cfg, out_dir=a.out, resume=a.resume, progress=True, override=set_names)
    except (ConfigMismatchError, FileExistsError) as e:
        p.error(str(e))
    last = r.metrics[-1] if r.metrics else {}
    print(f"done {a.mode}: {r.iterations} it, {r.env_steps/1e6:.1f} M steps, {r.wall_s:.0f} s, "
          f"episode_return {float(last.get('episode_return', float('nan'))):.3f}, "
          f"vel_error {float(last.get('vel_error', float('nan'))):.3f}")


if __name__ == "__main__":
    main()
