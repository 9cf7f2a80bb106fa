"""PPO training: rollouts, updates, resume (docs/model.md §9).

``train(mode, ...)`` trains one stiffness mode and writes a policy folder into ``out_dir`` (the format:
:mod:`vs_paper.checkpoint`), with a checkpoint every ``checkpoint_every`` iterations; ``train_many``
trains several side by side in one program. Both hand the loop (resets, checkpoints, time budget,
signals, ``on_iteration``) to :func:`vs_paper.loop.drive`.

``resume=True`` continues from the newest checkpoint in ``out_dir`` (envs restart from a full reset,
as the authors' loop does after every evaluation).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from vs_paper import checkpoint, config, loop, paper, ppo
from vs_paper.config import SMOKE, TrainConfig  # noqa: F401  (their home is config.py)
from vs_paper.env import EnvConfig, make_env
from vs_paper.policies import policy_spec
from vs_paper.ppo import pad_params, unpad_params




# ---- building the configs: one way for the notebook, the CLI and scripts ---------------------------------
#: the length of a run can be given either way; a later override of one replaces the other
_LENGTH = ("num_iterations", "num_timesteps")


def override_names() -> list[str]:
    """Every name :func:`configs_from` accepts: TrainConfig and EnvConfig fields (nested ones dotted,
    e.g. ``domain_rand.enabled``) and ``num_timesteps``."""
    return config.field_names(TrainConfig) + config.field_names(EnvConfig) + ["num_timesteps"]


def configs_from(*overrides: Mapping[str, Any] | None, env_config: EnvConfig | None = None,
                 train_config: TrainConfig | None = None) -> tuple[EnvConfig, TrainConfig]:
    """``(EnvConfig, TrainConfig)`` with override dicts applied in order (a later one wins; None values
    are skipped, so an unset notebook parameter keeps the earlier value).

    Keys: any TrainConfig field (``num_envs``), any EnvConfig field (``blind``), nested fields dotted
    (``domain_rand.enabled``, ``push.enabled``), or ``num_timesteps`` [env steps], which sets
    ``num_iterations = max(1, num_timesteps // (num_envs · unroll_length))`` with the final sizes.
    E.g. ``configs_from(SMOKE if smoke else None, {"seed": 1})``. Unknown names raise ValueError,
    values of the wrong type TypeError.
    """
    merged: dict[str, Any] = {}
    for layer in overrides:
        for k, v in (layer or {}).items():
            if v is None:
                continue
            if k in _LENGTH:
                for n in _LENGTH:
                    merged.pop(n, None)
            merged[k] = v
    steps = merged.pop("num_timesteps", None)
    env_names = {f.name for f in dataclasses.fields(EnvConfig)}
    env_over = {k: v for k, v in merged.items() if k.split(".")[0] in env_names}
    train_over = {k: v for k, v in merged.items() if k not in env_over}
    unknown = [k for k in train_over if k.split(".")[0] not in {f.name for f in dataclasses.fields(TrainConfig)}]
    if unknown:
        raise ValueError(f"unknown config fields {unknown}; valid: {override_names()}")
    tcfg = config.replace(train_config or TrainConfig(), train_over)
    if steps is not None:
        steps = config.coerce(steps, int, "num_timesteps")
        tcfg = dataclasses.replace(tcfg, num_iterations=max(1, steps // tcfg.steps_per_iteration))
    return config.replace(env_config or EnvConfig(), env_over), tcfg


# ---- the jitted iteration -----------------------------------------------------------------------------
def make_iteration(env, cfg: TrainConfig, tx):
    """Return ``iteration(params, opt_state, lr, env_state, ep, key, task) -> (..., metrics)`` (jit it).

    ``task``: the env's :class:`~vs_paper.env.Task` (stiffness mode as arrays), or None for an env without
    tasks. vmap ``iteration`` over stacked params, states and tasks to train several policies in one program.
    """
    T, B = cfg.unroll_length, cfg.num_envs
    n = T * B
    if n % cfg.num_minibatches:
        raise ValueError(f"num_envs·unroll_length = {n} is not divisible by num_minibatches={cfg.num_minibatches}")

    def rollout(params, env_state, ep, key, task):
        if task is None:
            step_fn, mask = jax.vmap(env.step), None
        else:
            step_fn, mask = jax.vmap(lambda s, a: env.step(s, a, task)), task.mode.act_mask

        def one(carry, k):
            state, ep_ret, ep_len = carry
            obs, priv = state.obs["state"], state.obs["privileged_state"]
            action, logp, mean = ppo.sample_action(params, obs, k, mask)
            v = ppo.value(params, priv)
            nxt = step_fn(state, action)
            ep_ret, ep_len = ep_ret + nxt.reward, ep_len + 1.0
            d = nxt.done
            fin = (jnp.sum(ep_ret * d), jnp.sum(ep_len * d), jnp.sum(d))
            ep_ret, ep_len = ep_ret * (1 - d), ep_len * (1 - d)
            out = dict(obs=obs, priv=priv, action=action, logp=logp, mean=mean, value=v, reward=nxt.reward,
                       done=d, trunc=nxt.info["truncation"], fin=fin,
                       metrics={k_: jnp.mean(v_) for k_, v_ in nxt.metrics.items()})
            return (nxt, ep_ret, ep_len), out

        (state, ep_ret, ep_len), traj = jax.lax.scan(one, (env_state, *ep), jax.random.split(key, T))
        return state, (ep_ret, ep_len), traj

    def iteration(params, opt_state, lr, env_state, ep, key, task=None):
        mask = None if task is None else task.mode.act_mask
        k_roll, k_perm = jax.random.split(key)
        env_state, ep, tr = rollout(params, env_state, ep, k_roll, task)
        last_v = ppo.value(params, env_state.obs["privileged_state"])
        adv, ret = ppo.compute_gae(tr["reward"], tr["value"], tr["done"], last_v, cfg.gamma, cfg.gae_lambda,
                                   truncation=tr["trunc"])
        flat = lambda x: x.reshape((n,) + x.shape[2:])  # noqa: E731
        std_old = jnp.abs(params["std"]) + 1e-6
        data = ppo.Batch(flat(tr["obs"]), flat(tr["priv"]), flat(tr["action"]), flat(tr["logp"]), flat(tr["mean"]),
                         std_old, flat(tr["value"]), ppo.normalize(flat(adv)), flat(ret))
        # one permutation for all epochs, as the authors' buffer does (docs/model.md §9.3)
        perm = jax.random.permutation(k_perm, n).reshape(cfg.num_minibatches, -1)
        order = jnp.tile(perm, (cfg.num_epochs, 1))

        def mb_step(carry, idx):
            params, opt_state, lr = carry
            batch = data._replace(**{f: getattr(data, f)[idx] for f in data._fields if f != "std"})
            (loss, aux), grads = jax.value_and_grad(ppo.ppo_loss, has_aux=True)(
                params, batch, cfg.clip, cfg.value_clip, cfg.vf_coef, cfg.ent_coef, mask)
            lr = ppo.adapt_lr(lr, aux["kl"], cfg.desired_kl, cfg.lr_min, cfg.lr_max)
            updates, opt_state = tx.update(grads, opt_state, params)
            params = jax.tree.map(lambda p, u: p - lr * u, params, updates)
            return (params, opt_state, lr), dict(aux, loss=loss)

        (params, opt_state, lr), aux = jax.lax.scan(mb_step, (params, opt_state, lr), order)
        fr, fl, fn = tr["fin"]
        m = {k: jnp.mean(v) for k, v in tr["metrics"].items()}
        m.update({k: jnp.mean(v) for k, v in aux.items()})
        m.update(reward_per_step=jnp.mean(tr["reward"]), episodes=jnp.sum(fn),
                 episode_return=jnp.sum(fr) / jnp.maximum(jnp.sum(fn), 1.0),
                 episode_length=jnp.sum(fl) / jnp.maximum(jnp.sum(fn), 1.0),
                 lr=lr, std=jnp.mean(jnp.abs(params["std"])), clipped_reward_frac=jnp.mean(tr["reward"] <= 0.0))
        return params, opt_state, lr, env_state, ep, m

    return iteration


def make_optimizer(cfg: TrainConfig):
    # lr is applied outside optax so the KL rule can change it per minibatch
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.scale_by_adam())


def _shard(tree, n_dev: int):
    if n_dev <= 1:
        return tree
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()[:n_dev]), ("envs",))
    batch = NamedSharding(mesh, PartitionSpec("envs"))
    return jax.device_put(tree, batch)


class _State(NamedTuple):
    """What the loop carries from one iteration to the next (for train_many: each stacked over policies)."""
    params: Any
    opt_state: Any
    lr: Any
    env_state: Any
    ep: Any  # (episode return, episode length) so far, per env
    key: Any


@dataclass
class TrainResult:
    params: dict
    metrics: list[dict]
    out_dir: Path | None
    iterations: int
    env_steps: int
    wall_s: float


def train(mode, env_config: EnvConfig | None = None, train_config: TrainConfig | None = None,
          out_dir: str | os.PathLike | None = None, resume: bool = False, progress: bool = True,
          env: Any = None, on_iteration: Callable[[int, Any], bool] | None = None,
          override: Sequence[str] = ()) -> TrainResult:
    """Train ``mode`` with PPO. ``env`` may be any env with the same interface (tests use a toy env).

    ``resume=True`` continues the run in ``out_dir`` with its saved configs: a config given now that
    differs from them is a ValueError naming the fields, except the :data:`RUN_CONTROL` ones and those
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
    params, opt_state, lr, key, start_it, rows, overrides = _start_state(out, params, tx, cfg, key, resume,
                                                                         env_config, override)
    task = getattr(env, "task", None)

    iteration = jax.jit(make_iteration(env, cfg, tx), donate_argnums=(3,))
    reset_fn = jax.jit(jax.vmap(env.reset) if task is None else jax.vmap(lambda k: env.reset(k, task)))

    key = jax.random.fold_in(key, start_it)  # a resumed run draws new noise

    def reset(s: _State) -> _State:
        key, k_reset = jax.random.split(s.key)
        return s._replace(key=key, env_state=_shard(reset_fn(jax.random.split(k_reset, cfg.num_envs)), n_dev),
                          ep=(jnp.zeros(cfg.num_envs), jnp.zeros(cfg.num_envs)))

    def iterate(s: _State):
        key, k_it = jax.random.split(s.key)
        params, opt_state, lr, env_state, ep, m = iteration(s.params, s.opt_state, s.lr, s.env_state, s.ep, k_it, task)
        return _State(params, opt_state, lr, env_state, ep, key), m

    def record(it, m, wall_s, dt):
        m = _metrics_row({k: float(v) for k, v in m.items()}, it, cfg, wall_s, dt, mode)
        rows.append(m)
        if out is not None:
            checkpoint.append_metrics(out, m, first=(len(rows) == 1))
        return dict(steps=f"{m['env_steps']/1e6:.1f}M", sps=f"{m['steps_per_s']/1e3:.0f}k",
                    ep_rew=f"{m['episode_return']:.2f}", ep_len=f"{m['episode_length']:.0f}",
                    vel_err=f"{m['vel_error']:.2f}")

    def save(it, s: _State):
        # the env's StiffnessMode: meta.json records its definition, registered or not
        checkpoint.save_checkpoint(out, it, s.params, s.opt_state, s.lr, s.key, cfg, getattr(env, "mode", mode_spec),
                                   env, extra={"resume_overrides": overrides} if overrides else None)

    s, it, wall = loop.drive(_State(params, opt_state, lr, None, None, key), start_it, cfg, iterate, record, reset,
                             save=save if out is not None else None,
                             on_iteration=None if on_iteration is None else lambda it, s: on_iteration(it, s.params),
                             progress=f"train {mode}" if progress else None)
    return TrainResult(params=s.params, metrics=rows, out_dir=out, iterations=it,
                       env_steps=it * cfg.steps_per_iteration, wall_s=wall)


def _metrics_row(m: dict, it: int, cfg: TrainConfig, wall_s: float, dt: float, name: str) -> dict:
    """One metrics.csv row: an iteration's metrics plus its counters; raises on a non-finite loss or reward."""
    m.update(iteration=it, env_steps=it * cfg.steps_per_iteration, wall_s=wall_s,
             steps_per_s=cfg.steps_per_iteration / max(dt, 1e-9))
    if not all(math.isfinite(m[k]) for k in ("loss", "reward_per_step")):
        raise FloatingPointError(f"{name}: non-finite loss or reward at iteration {it}: {m}. Lower the learning "
                                 "rate or check the env for NaNs (metric 'nan').")
    return m


#: TrainConfig fields a resume may change without naming them: how long and how the run is driven, not
#: what it learns (gpu.sh passes its own --iterations, --time-budget and --checkpoint-every each time)
RUN_CONTROL = ("num_iterations", "time_budget_s", "checkpoint_every", "devices")


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def config_changes(saved, given) -> dict[str, tuple]:
    """``{dotted field: (saved value, given value)}`` where two configs (or tuples of configs, e.g.
    ``(EnvConfig, TrainConfig)``) differ, in the names of ``--set`` (``domain_rand.enabled``,
    ``reward_weights.power``)."""
    def flat(cs):
        out = {}
        for c in cs if isinstance(cs, tuple) else (cs,):
            out.update(_flat(checkpoint.config_to_dict(c)))
        return out

    a, b = flat(saved), flat(given)
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


class ConfigMismatchError(ValueError):
    """A resume given settings that contradict the run's saved configs."""


def _check_resume(out: Path, env_config, cfg: TrainConfig, override) -> list[dict]:
    """The saved run's configs against the ones given now: a difference is a ValueError naming the field,
    unless the field is in :data:`RUN_CONTROL` or in ``override`` (changed on purpose). Returns the
    overridden fields as meta.json records them."""
    if not ((out / "env_config.json").is_file() and (out / "train_config.json").is_file()):
        return []
    saved = checkpoint.read_configs(out)
    changes = config_changes(saved, (env_config, cfg))
    refused = {k: v for k, v in changes.items() if k not in RUN_CONTROL and k not in override}
    if refused:
        files = {k: "train_config.json" if k.split(".")[0] in {f.name for f in dataclasses.fields(TrainConfig)}
                 else "env_config.json" for k in refused}
        raise ConfigMismatchError(
            f"resuming {out} with settings that contradict the saved run: "
            + "; ".join(f"{k} is {a!r} in {files[k]}, {b!r} now" for k, (a, b) in refused.items())
            + ". A resume keeps the run's saved configs: leave these settings out, or change them on purpose "
            "(recorded in meta.json) with " + " ".join(f"--set {k}={b!r}" for k, (a, b) in refused.items())
            + f" (train(..., override={sorted(refused)}))")
    return [{"field": k, "saved": a, "now": b} for k, (a, b) in changes.items() if k in override]


def _start_state(out: Path | None, params, tx, cfg: TrainConfig, key, resume: bool, env_config, override=()):
    """(params, opt_state, lr, key, start iteration, metrics rows, resume overrides) for a run writing into
    ``out``: fresh, from the newest checkpoint, or from a committed ``params.npz`` (fresh Adam state).

    A resume keeps the saved configs (:func:`_check_resume`); the overrides returned are every resume's
    so far, for meta.json. Writes the configs unless the saved ones are the same."""
    opt_state = tx.init(params)
    lr = jnp.float32(cfg.learning_rate)
    start_it, rows, overrides = 0, [], []
    if out is None:
        return params, opt_state, lr, key, start_it, rows, overrides
    unknown = sorted(k for k in override if k not in override_names())
    if unknown:
        raise ConfigMismatchError(f"override {unknown}: not config fields; valid: {override_names()}")
    ck = checkpoint.latest_checkpoint(out)
    committed = (out / "params.npz").is_file() and (out / "meta.json").is_file()
    if not resume and (ck is not None or (out / "params.npz").is_file()):
        raise FileExistsError(f"{out} already holds a policy or checkpoints; pass resume=True to continue or pick a new out_dir")
    if resume and (ck is not None or committed):
        changed = _check_resume(out, env_config, cfg, set(override))  # before any state is loaded
        if ck is not None:
            state, start_it = checkpoint.load_checkpoint(ck, {"params": params, "opt": opt_state, "lr": lr, "key": key})
            params, opt_state, lr, key = state["params"], state["opt"], state["lr"], state["key"]
        else:  # a committed policy (params only, no optimizer state): continue with a fresh Adam state
            params = checkpoint.load_params(out, params)
            start_it = int(checkpoint.read_meta(out)["iterations"])
        rows = checkpoint.metrics_until(out, start_it)
        if ck is None and rows:
            lr = jnp.float32(float(rows[-1]["lr"]))
        prior = checkpoint.read_meta(out).get("resume_overrides", []) if (out / "meta.json").is_file() else []
        overrides = prior + [{"at_iteration": start_it, **c} for c in changed]
    out.mkdir(parents=True, exist_ok=True)
    same = resume and (out / "env_config.json").is_file() and (out / "train_config.json").is_file() and not (
        config_changes(checkpoint.read_configs(out), (env_config, cfg)))
    if not same:
        checkpoint.write_configs(out, env_config, cfg)
    return params, opt_state, lr, key, start_it, rows, overrides


# ---- several policies in one program ---------------------------------------------------------------
def _is_params(x) -> bool:
    return isinstance(x, dict) and set(x) == {"actor", "critic", "std"}


def _map_params(fn, tree):
    """Apply ``fn`` to every parameter-shaped dict in ``tree`` (the params, Adam's moments)."""
    return jax.tree.map(lambda x: fn(x) if _is_params(x) else x, tree, is_leaf=_is_params)


def _stack(trees):
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


def _index(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


#: TrainConfig fields besides ``seed`` that may differ between the members of one program (each member's
#: parameters are initialized on their own)
PER_MEMBER_TRAIN_FIELDS = ("init_std",)


def arm_configs(arms: Mapping[str, Mapping[str, Any]] | None, env_config: EnvConfig,
                train_config: TrainConfig) -> dict[str | None, tuple[EnvConfig, TrainConfig, dict]]:
    """``{arm: (EnvConfig, TrainConfig, overrides)}`` of :func:`train_many`'s ``arms``, each arm's overrides
    (as :func:`configs_from` takes them) applied to the run's configs; ``{None: (env_config, train_config,
    {})}`` without arms. One program steps every member with one env and one PPO, so an arm may change
    only :data:`vs_paper.env.PER_TASK_FIELDS` (but ``blind``: a policy's name says that, ``PLS_blind``) and
    :data:`PER_MEMBER_TRAIN_FIELDS`; anything else raises, naming the arm and the field."""
    from vs_paper.env import PER_TASK_FIELDS

    if not arms:
        return {None: (env_config, train_config, {})}
    out = {}
    allowed = (set(PER_TASK_FIELDS) - {"blind"}) | set(PER_MEMBER_TRAIN_FIELDS)
    for arm, over in arms.items():
        if not arm or not str(arm).replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"arm name {arm!r}: use letters, digits, '_' and '-' (it names a folder)")
        over = dict(over or {})
        bad = sorted(k for k in over if k not in allowed)
        if bad:
            raise ValueError(f"arm {arm!r} sets {bad}, which one program cannot vary between its policies; "
                             f"an arm may set {sorted(allowed)} (run other changes as separate programs)")
        e, t = configs_from(over, env_config=env_config, train_config=train_config)
        out[str(arm)] = (e, t, over)
    return out


@dataclass
class _Member:
    name: str
    mode: str
    out: Path
    obs_idx: np.ndarray
    priv_idx: np.ndarray
    sizes: Any  # observation_size / action_size of the policy's own (unpadded) env
    start_it: int
    rows: list
    cfg: TrainConfig  # the run's config with this member's seed (and arm)
    arm: str | None = None
    arm_overrides: dict | None = None
    overrides: list = dataclasses.field(default_factory=list)  # meta.json's resume_overrides


def train_many(policies=paper.POLICIES, env_config: EnvConfig | None = None,
               train_config: TrainConfig | None = None, out_root: str | os.PathLike = "data/policies",
               resume: bool = False, progress: bool = True, seeds=None,
               arms: Mapping[str, Mapping[str, Any]] | None = None, override: Sequence[str] = (),
               on_iteration: Callable[[int, dict], bool] | None = None) -> dict:
    """Train several policies (e.g. every stiffness mode) side by side in one jitted program.

    Each policy gets ``train_config.num_envs`` envs; actions are padded to the largest mode's size and
    the padded dims masked, so each policy learns exactly what it would alone, while the GPU steps all
    envs in one batch (a bigger batch runs MJX far more efficiently than several processes sharing a
    card). Each policy is written to ``out_root/<name>/seed<seed>/`` in the single-policy format of
    :func:`train` (resumable by either function). ``policies``: names like ``"PLS"`` or ``"PLS_blind"``.

    ``seeds`` (e.g. ``(1, 2)``): train every policy once per seed in the same program, each member
    exactly as it would be with ``train_config.seed`` set to that seed (same keys, same folder
    ``<name>/seed<N>/``, its own ``train_config.json``). Default: ``(train_config.seed,)``. Returns
    ``{name: TrainResult}`` for one seed, ``{(name, seed): TrainResult}`` for several.

    ``arms`` (e.g. ``{"control": {}, "A": {"reward_params.kp_limit_units": "nm_per_rad"}}``): train every
    policy and seed once per arm, each with the arm's config overrides (see :func:`arm_configs` for what an
    arm may change), into ``out_root/<arm>/<name>/seed<N>/``; meta.json records the arm and its overrides.
    The results are then keyed ``(arm, name, seed)``.

    SIGTERM (e.g. ``kill <pid>`` of a detached job) or SIGINT checkpoints every policy after the current
    iteration and returns, as the time budget does. ``resume`` and ``override``: as :func:`train`, for
    each policy (its saved configs against the run's, with its arm's, blindness and seed).
    ``on_iteration(it, params)``: as :func:`train`'s, with ``params`` keyed as the result (each policy's
    own, unpadded, params); True stops every policy there, with a checkpoint.
    """
    import types
    import zlib

    from vs_paper import stiffness

    cfg = (train_config or TrainConfig()).check()
    base_cfg = env_config or EnvConfig()
    if cfg.devices != 1:
        raise ValueError("train_many runs on one device (devices=1); several devices: one train_many per device")
    if len(set(policies)) != len(policies) or not policies:
        raise ValueError(f"policies must be distinct names, got {policies}")
    seeds = (cfg.seed,) if seeds is None else tuple(seeds)
    if not seeds or len(set(seeds)) != len(seeds) or not all(isinstance(x, int) and x >= 0 for x in seeds):
        raise ValueError(f"seeds must be distinct integers >= 0, got {seeds}")
    names = list(policies)
    arm_cfgs = arm_configs(arms, base_cfg, cfg)
    # one member per (seed, arm, policy), seed-major
    combos = [(x, arm, n) for x in seeds for arm in arm_cfgs for n in names]
    policies = [n for _, _, n in combos]
    member_seeds = [x for x, _, _ in combos]
    member_arms = [arm for _, arm, _ in combos]
    specs = [policy_spec(n) for n in policies]
    pad = max(stiffness.get_mode(m).action_size for m, _ in specs)
    # the program's env reports kp_nonpositive when any member runs unclipped
    clip_all = all(e.clip_kp for e, _, _ in arm_cfgs.values())
    env = make_env(specs[0][0], dataclasses.replace(base_cfg, blind=False, clip_kp=clip_all), action_size=pad)
    tasks = _stack([env.task_for(m, b, arm_cfgs[arm][0]) for (m, b), arm in zip(specs, member_arms)])
    tx = make_optimizer(cfg)
    obs_p, priv_p = env.observation_size["state"][0], env.observation_size["privileged_state"][0]
    members, params_l, opt_l, lr_l, key_l = [], [], [], [], []
    for name, (mode, blind), seed, arm in zip(policies, specs, member_seeds, member_arms):
        env_cfg_a, cfg_a, arm_over = arm_cfgs[arm]
        cfg_m = dataclasses.replace(cfg_a, seed=seed)
        a = stiffness.get_mode(mode).action_size
        obs_idx, priv_idx = env.observation_index(a)
        # a stream per policy: seed 0 of two modes must not share noise
        key = jax.random.fold_in(jax.random.PRNGKey(seed), zlib.crc32(name.encode()) & 0x7FFFFFFF)
        key, k_init = jax.random.split(key)
        own = ppo.init_params(k_init, len(obs_idx), len(priv_idx), a, cfg.hidden, cfg.n_blocks, cfg_m.init_std,
                              cfg.actor_out_scale)
        out = Path(out_root) / (arm or "") / name / f"seed{seed}"
        # an arm's overrides are named on purpose too: a resumed committed policy takes them (meta.json records both)
        own, opt, lr, key, start_it, rows, overrides = _start_state(out, own, tx, cfg_m, key, resume,
                                                                    dataclasses.replace(env_cfg_a, blind=blind),
                                                                    set(override) | set(arm_over))
        template = ppo.init_params(k_init, obs_p, priv_p, pad, cfg.hidden, cfg.n_blocks, cfg.init_std,
                                   cfg.actor_out_scale)
        params_l.append(pad_params(own, template, obs_idx, priv_idx, a))
        zeros = jax.tree.map(jnp.zeros_like, template)
        opt_l.append(_map_params(lambda q: pad_params(q, zeros, obs_idx, priv_idx, a), opt))
        lr_l.append(lr)
        key_l.append(jax.random.fold_in(key, start_it))  # as train() does: a resumed run draws new noise
        sizes = types.SimpleNamespace(observation_size={"state": (len(obs_idx),), "privileged_state": (len(priv_idx),)},
                                      action_size=a)
        members.append(_Member(name, mode, out, obs_idx, priv_idx, sizes, start_it, rows, cfg_m, arm, arm_over,
                               overrides))
    if len({m.start_it for m in members}) > 1:
        # one program advances all members together; mixed starts would overrun num_iterations
        raise ValueError("resumed policies are at different iterations ("
                         + ", ".join(f"{m.out}: {m.start_it}" for m in members)
                         + "); resume them in separate train_many calls")
    P = len(policies)
    iteration = jax.jit(jax.vmap(make_iteration(env, cfg, tx)), donate_argnums=(3,))
    reset_fn = jax.jit(jax.vmap(lambda ks, t: jax.vmap(lambda k: env.reset(k, t))(ks)))
    result_keys = [(m.arm, m.name, m.cfg.seed) if arms else m.name if len(seeds) == 1 else (m.name, m.cfg.seed)
                   for m in members]

    def own(tree, i):
        """Member ``i``'s own (unpadded) params, or Adam state, out of the stacked ``tree``."""
        mem = members[i]
        return _map_params(lambda q: unpad_params(q, mem.obs_idx, mem.priv_idx, mem.sizes.action_size),
                           _index(tree, i))

    def reset(s: _State) -> _State:
        ks = jax.vmap(lambda k: jax.random.split(k, cfg.num_envs + 1))(s.key)  # [P, B+1, 2]
        return s._replace(key=ks[:, 0], env_state=reset_fn(ks[:, 1:], tasks),
                          ep=(jnp.zeros((P, cfg.num_envs)), jnp.zeros((P, cfg.num_envs))))

    def iterate(s: _State):
        ks = jax.vmap(jax.random.split)(s.key)
        params, opt_state, lr, env_state, ep, m = iteration(s.params, s.opt_state, s.lr, s.env_state, s.ep, ks[:, 1],
                                                            tasks)
        return _State(params, opt_state, lr, env_state, ep, ks[:, 0]), m

    def record(it, m, wall_s, dt):
        m = {k: np.asarray(v, np.float64) for k, v in m.items()}
        for i, mem in enumerate(members):
            row = _metrics_row({k: float(v[i]) for k, v in m.items()}, it, cfg, wall_s, dt, mem.name)
            mem.rows.append(row)
            checkpoint.append_metrics(mem.out, row, first=(len(mem.rows) == 1))
        return dict(sps=f"{P * cfg.steps_per_iteration / max(dt, 1e-9) / 1e3:.0f}k",
                    vel_err="/".join(f"{float(x):.2f}" for x in m["vel_error"]))

    def save(it, s: _State):
        for i, mem in enumerate(members):
            checkpoint.save_checkpoint(mem.out, it, own(s.params, i), own(s.opt_state, i), s.lr[i], s.key[i], mem.cfg,
                                       mem.mode, mem.sizes,
                                       extra={"program": names, "program_seeds": list(seeds),
                                              "blind": policy_spec(mem.name)[1], "started_at_iteration": mem.start_it,
                                              **({"arm": mem.arm, "arm_overrides": mem.arm_overrides,
                                                  "program_arms": list(arm_cfgs)} if mem.arm else {}),
                                              **({"resume_overrides": mem.overrides} if mem.overrides else {})})

    def each(it, s: _State):
        return on_iteration(it, {k: own(s.params, i) for i, k in enumerate(result_keys)})

    state = _State(_stack(params_l), _stack(opt_l), jnp.stack(lr_l), None, None, jnp.stack(key_l))
    s, it, wall = loop.drive(state, members[0].start_it, cfg, iterate, record, reset, save=save,
                             on_iteration=None if on_iteration is None else each,
                             progress=f"train {P} policies" if progress else None)
    return {k: TrainResult(params=own(s.params, i), metrics=mem.rows, out_dir=mem.out, iterations=it,
                           env_steps=it * cfg.steps_per_iteration, wall_s=wall)
            for i, (k, mem) in enumerate(zip(result_keys, members))}


def _resume_base(a, arms) -> dict:
    """``{"env_config", "train_config"}`` that a resume from the command line starts from: the configs
    saved in the run's folders (``--out``, or the first existing ``<out-root>/[<arm>/]<policy>/seed<N>``),
    so that a flag not given keeps its saved value; ``{}`` without a saved run. Blindness and seed are each
    member's own (train_many sets them); so are an arm's overrides: a field one arm overrides is taken from
    a folder of an arm that does not (an arm without overrides saved the run's own configs)."""
    if a.mode:
        folders = {None: [Path(a.out)]}
    else:
        folders = {arm: [Path(a.out_root) / (arm or "") / n / f"seed{s}" for s in (a.seeds or [a.seed or 0])
                         for n in a.policies] for arm in (list(arms) if arms else [None])}
    over = {arm: dict((arms or {}).get(arm) or {}) for arm in folders}
    saved = {}
    for arm in sorted(folders, key=lambda x: len(over[x])):
        d = next((d for d in folders[arm] if (d / "env_config.json").is_file() and (d / "train_config.json").is_file()),
                 None)
        if d is not None:
            saved[arm] = checkpoint.read_configs(d)
    if not saved:
        return {}
    first = next(iter(saved))
    env_saved, train_saved = saved[first]
    for field in over[first]:
        donor = next((arm for arm in saved if field not in over[arm]), None)
        if donor is not None:
            value = {k: v for c in saved[donor] for k, v in _flat(checkpoint.config_to_dict(c)).items()}[field]
            env_saved, train_saved = configs_from({field: value}, env_config=env_saved, train_config=train_saved)
    return {"env_config": dataclasses.replace(env_saved, blind=False) if a.policies else env_saved,
            "train_config": train_saved}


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
            base = _resume_base(a, arms)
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
                                 override=set_names)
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
