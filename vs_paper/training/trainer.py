"""The trainer: one or several policies trained side by side in one jitted program (docs/model.md §9.5).

:func:`train_many` is the only training loop; :func:`train` is it with one member. Its steps:
:func:`_plan` (the members), :func:`_start_member` (each one's start, fresh or resumed), :class:`_Program`
(what the loop driver, :func:`vs_paper.training.loop.drive`, calls each iteration).
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import checkpoint, metrics, paper, ppo
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig, make_env
from vs_paper.policy_settings import PolicySettings, with_overrides
from vs_paper.training import loop
from vs_paper.training.iteration import (TrainResult, TrainState, env_steps_counter, make_iteration, make_optimizer, metrics_row,
                                start_carry)
from vs_paper.policies import policy_spec
from vs_paper.ppo import pad_params, unpad_params
from vs_paper.training.resume import start_state
from vs_paper.run_config import arm_configs


def _is_params(x) -> bool:
    return isinstance(x, dict) and set(x) == {"actor", "critic", "std"}


def _map_params(fn, tree):
    """Apply ``fn`` to every parameter-shaped dict in ``tree`` (the params, Adam's moments)."""
    return jax.tree.map(lambda x: fn(x) if _is_params(x) else x, tree, is_leaf=_is_params)


def _stack(trees):
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


def _index(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def _device_count(cfg: TrainConfig) -> int:
    """How many local devices the env batch is sharded over (``cfg.devices``, 0: all), checked."""
    n_dev = len(jax.devices()) if cfg.devices == 0 else cfg.devices
    if n_dev > len(jax.devices()):
        raise ValueError(f"devices={cfg.devices} but only {len(jax.devices())} are visible")
    if cfg.num_envs % n_dev:
        raise ValueError(f"num_envs={cfg.num_envs} must divide evenly over {n_dev} devices")
    return n_dev


def _warp_worlds(env_config: EnvConfig, cfg: TrainConfig, members: int, n_dev: int) -> dict:
    """``make_env``'s ``worlds`` for a program of ``members`` policies under ``physics_impl="warp"`` (MJX's
    Warp physics sizes one contact buffer for every env the program steps), ``{}`` otherwise."""
    if env_config.physics_impl != "warp":
        return {}
    if n_dev > 1:
        raise ValueError(f"EnvConfig.physics_impl='warp' runs on one device (devices={cfg.devices} asks for {n_dev}): "
                         "its contact buffer is shared by all envs, not split over devices")
    return {"worlds": members * cfg.num_envs}


def _shard_envs(tree, n_dev: int):
    """``tree`` ([P, num_envs, ...] leaves) with its env axis split over ``n_dev`` devices."""
    if n_dev <= 1:
        return tree
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()[:n_dev]), ("envs",))
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec(None, "envs")))


def _resolve(item, custom_env: bool) -> tuple[str, Any, bool]:
    """``(name, mode, blind)`` of one entry of :func:`train_many`'s ``policies``: a policy name (``"PLS"``,
    ``"PLS_blind"``), a :class:`~vs_paper.stiffness.StiffnessMode`, a ``(mode, blind)`` pair or a
    :class:`~vs_paper.policy_settings.PolicySettings`. With a custom env any name is the mode's (a test's
    toy env has no stiffness mode)."""
    if isinstance(item, PolicySettings):
        return item.name, item.mode, item.blind
    if isinstance(item, tuple):
        mode, blind = item
        name = getattr(mode, "name", mode)
        if not isinstance(name, str) or not isinstance(blind, bool):
            raise ValueError(f"policies entry {item!r}: give (mode or mode name, blind: bool)")
        return (f"{name}_blind" if blind else name), mode, blind
    if not isinstance(item, str):
        return item.name, item, False
    if custom_env:
        return item, item, False
    mode, blind = policy_spec(item)
    return item, mode, blind


def _arm_policies(arm_policies, arm_cfgs, names) -> dict[str, list[str]]:
    """``arm_policies`` checked against the program's arms and policies: ``{arm: [policy, ...]}``."""
    out = {}
    for arm, pols in (arm_policies or {}).items():
        if arm not in arm_cfgs or arm is None:
            raise ValueError(f"arm_policies names the arm {arm!r}, which is not one of the program's arms "
                             f"{[a for a in arm_cfgs if a is not None]}")
        pols = list(pols)
        bad = [n for n in pols if n not in names]
        if bad or not pols or len(set(pols)) != len(pols):
            raise ValueError(f"arm_policies[{arm!r}] = {pols}: give distinct policies of the program {names}")
        out[arm] = pols
    return out


def _member_settings(item, mode, blind: bool, arm_policy: PolicySettings, arm_over: dict) -> PolicySettings:
    """A member's own settings: an entry given as PolicySettings with its arm's overrides on top, else
    the run's defaults under the member's arm (``arm_policy``) with the entry's mode and blindness."""
    if isinstance(item, PolicySettings):
        return with_overrides(item, arm_over)
    return dataclasses.replace(arm_policy, mode=mode, blind=blind)


@dataclass
class _Member:
    name: str
    mode: Any  # a registered mode's name or a StiffnessMode
    settings: Any  # the member's PolicySettings (None for an env without tasks)
    out: Path | None
    obs_idx: np.ndarray
    priv_idx: np.ndarray
    sizes: Any  # observation_size / action_size of the policy's own (unpadded) env
    start_it: int
    rows: list
    cfg: TrainConfig  # the run's config with this member's seed (and arm)
    arm: str | None = None
    arm_overrides: dict | None = None
    overrides: list = dataclasses.field(default_factory=list)  # meta.json's resume_overrides


def _plan(policies, cfg: TrainConfig, base_cfg: EnvConfig, policy: PolicySettings, seeds, arms, arm_policies,
          single: bool, custom_env: bool):
    """The program's members as ``(seed, arm, name)``, seed-major, with ``{name: (entry, mode, blind)}``, the
    checked seeds and ``{arm: (EnvConfig, TrainConfig, PolicySettings, overrides)}``; ValueError naming what
    is wrong."""
    resolved = [_resolve(p, custom_env) for p in policies]
    items = {n: p for (n, _, _), p in zip(resolved, policies)}
    names = [n for n, _, _ in resolved]
    if len(set(names)) != len(names) or not names:
        raise ValueError(f"policies must be distinct names, got {names}")
    seeds = (cfg.seed,) if seeds is None else tuple(seeds)
    if not seeds or len(set(seeds)) != len(seeds) or not all(isinstance(x, int) and x >= 0 for x in seeds):
        raise ValueError(f"seeds must be distinct integers >= 0, got {seeds}")
    arm_cfgs = arm_configs(arms, base_cfg, cfg, policy)
    only = _arm_policies(arm_policies, arm_cfgs, names)
    combos = [(x, arm, n) for x in seeds for arm in arm_cfgs for n in names if n in only.get(arm, names)]
    if single and len(combos) != 1:
        raise ValueError(f"out_dir and env are for a program of one policy and one seed, not {len(combos)}")
    return combos, {n: (items[n], m, b) for n, m, b in resolved}, names, seeds, arm_cfgs


def _start_member(env, tx, cfg: TrainConfig, combo, settings, arm_cfg, pad: int, out: Path | None, resume: bool,
                  override, has_tasks: bool):
    """One member's :class:`_Member` and its padded start ``(params, Adam state, lr, key)``: fresh, or
    resumed from ``out`` (:func:`vs_paper.training.resume.start_state`)."""
    import types
    import zlib

    from vs_paper import stiffness

    seed, arm, name = combo
    mode, blind = (settings.mode, settings.blind) if settings is not None else (name, False)
    env_cfg_a, cfg_a, _, arm_over = arm_cfg
    cfg_m = dataclasses.replace(cfg_a, seed=seed)
    obs_p, priv_p = env.observation_size["state"][0], env.observation_size["privileged_state"][0]
    if hasattr(env, "observation_index"):
        a = stiffness.get_mode(mode).action_size
        obs_idx, priv_idx = env.observation_index(a)
    else:
        a, obs_idx, priv_idx = pad, np.arange(obs_p), np.arange(priv_p)
    # a stream per policy: seed 0 of two modes must not share noise
    key = jax.random.fold_in(jax.random.PRNGKey(seed), zlib.crc32(name.encode()) & 0x7FFFFFFF)
    key, k_init = jax.random.split(key)
    own = ppo.init_params(k_init, len(obs_idx), len(priv_idx), a, cfg.hidden, cfg.n_blocks, cfg_m.init_std,
                          cfg.actor_out_scale)
    # an arm's overrides are named on purpose too: a resumed committed policy takes them (meta.json records both)
    own, opt, lr, key, start_it, rows, overrides = start_state(out, own, tx, cfg_m, key, resume, env_cfg_a,
                                                               settings, set(override) | set(arm_over))
    template = ppo.init_params(k_init, obs_p, priv_p, pad, cfg.hidden, cfg.n_blocks, cfg.init_std, cfg.actor_out_scale)
    zeros = jax.tree.map(jnp.zeros_like, template)
    start = (pad_params(own, template, obs_idx, priv_idx, a),
             _map_params(lambda q: pad_params(q, zeros, obs_idx, priv_idx, a), opt), lr,
             jax.random.fold_in(key, start_it))  # a resumed run draws new noise
    sizes = types.SimpleNamespace(observation_size={"state": (len(obs_idx),), "privileged_state": (len(priv_idx),)},
                                  action_size=a)
    saved_mode = mode if has_tasks else getattr(env, "mode", mode)  # a toy env's own mode, if it has one, for meta.json
    member = _Member(name, saved_mode, settings, out, obs_idx, priv_idx, sizes, start_it, rows, cfg_m, arm, arm_over,
                     overrides)
    return member, start


def _program_env(env, combos, spec_of, arm_cfgs, base_cfg: EnvConfig, cfg: TrainConfig, n_dev: int):
    """``(env, padded action size, each member's PolicySettings, their stacked Tasks)``: the one env of the
    program (built here unless given), padded to its largest mode. A toy env has no tasks and no settings; a
    Go2 env given ready-made trains its own policy's settings."""
    from vs_paper import stiffness

    given = env is not None
    if env is None:
        pad = max(stiffness.get_mode(spec_of[n][1]).action_size for _, _, n in combos)
        env = make_env(spec_of[combos[0][2]][1], base_cfg, action_size=pad,
                       **_warp_worlds(base_cfg, cfg, len(combos), n_dev))
    else:
        pad = env.action_size
    if not hasattr(env, "task_for"):
        return env, pad, [None] * len(combos), None
    settings = ([env.policy] if given else
                [_member_settings(spec_of[n][0], spec_of[n][1], spec_of[n][2], arm_cfgs[arm][2], arm_cfgs[arm][3])
                 for _, arm, n in combos])
    return env, pad, settings, _stack([env.task_for(x) for x in settings])


def _start_members(env, tx, cfg: TrainConfig, combos, settings, arm_cfgs, pad: int, has_tasks: bool, out_dir,
                   out_root, resume: bool, override):
    """Every member's :class:`_Member` and padded start (:func:`_start_member`), each in its folder
    ``out_root/[arm/]name/seed<N>`` (or ``out_dir``; None: none); resumed members must be at one iteration."""
    members, starts = [], []
    for combo, own in zip(combos, settings):
        seed, arm, name = combo
        out = (Path(out_dir) if out_dir is not None else None if out_root is None
               else Path(out_root) / (arm or "") / name / f"seed{seed}")
        member, start = _start_member(env, tx, cfg, combo, own, arm_cfgs[arm], pad, out, resume, override, has_tasks)
        members.append(member)
        starts.append(start)
    if len({m.start_it for m in members}) > 1:
        # one program advances all members together; mixed starts would overrun num_iterations
        raise ValueError("resumed policies are at different iterations ("
                         + ", ".join(f"{m.out}: {m.start_it}" for m in members)
                         + "); resume them in separate train_many calls")
    return members, starts


class _Program:
    """The members of one jitted program and what :func:`vs_paper.training.loop.drive` calls on their
    stacked state: a full reset, one iteration, record its metrics, save a checkpoint."""

    def __init__(self, env, tasks, members: list[_Member], cfg: TrainConfig, tx, n_dev: int, meta: dict,
                 arms: list, result_keys: list):
        self.env, self.tasks, self.members, self.cfg, self.n_dev = env, tasks, members, cfg, n_dev
        self.meta, self.arms, self.result_keys = meta, arms, result_keys
        # a member that saturates Kp has no Kp <= 0 path: its metrics.csv leaves the env's always-0 kp_nonpositive out
        self.saturates = np.asarray(tasks.saturate_kp) > 0 if tasks is not None else [True] * len(members)
        self.steps_at = [env_steps_counter(cfg, m.start_it, m.rows) for m in members]  # each member's own history
        self._iteration = jax.jit(jax.vmap(make_iteration(env, cfg, tx)), donate_argnums=(3,))
        self._reset = jax.jit(jax.vmap(lambda ks, t: jax.vmap(lambda k: env.reset(k) if t is None else env.reset(k, t))(ks)))
        # the authors' randomization (domain_rand.draw="run"): a full reset keeps each env's model parameters
        self._per_run = bool(getattr(env, "draws_per_run", False))
        self._reset_keep = jax.jit(jax.vmap(lambda ks, t, dr: jax.vmap(lambda k, d: env.reset(k, t, run_draws=d))(ks, dr)))

    def own(self, tree, i):
        """Member ``i``'s own (unpadded) params, or Adam state, out of the stacked ``tree``."""
        mem = self.members[i]
        return _map_params(lambda q: unpad_params(q, mem.obs_idx, mem.priv_idx, mem.sizes.action_size), _index(tree, i))

    def reset(self, s: TrainState) -> TrainState:
        ks = jax.vmap(lambda k: jax.random.split(k, self.cfg.num_envs + 1))(s.key)  # [P, B+1, 2]
        if self._per_run and s.env_state is not None:
            env_state = self._reset_keep(ks[:, 1:], self.tasks, s.env_state.info["dr"])
        else:
            env_state = self._reset(ks[:, 1:], self.tasks)
        env_state = _shard_envs(env_state, self.n_dev)
        return s._replace(key=ks[:, 0], env_state=env_state, ep=start_carry(env_state, self.cfg))

    def iterate(self, s: TrainState):
        ks = jax.vmap(jax.random.split)(s.key)
        params, opt_state, lr, env_state, ep, m = self._iteration(s.params, s.opt_state, s.lr, s.env_state, s.ep,
                                                                  ks[:, 1], self.tasks)
        return TrainState(params, opt_state, lr, env_state, ep, ks[:, 0]), m

    def record(self, it, m, wall_s, dt):
        """Append iteration ``it``'s row to every member's metrics (and metrics.csv); the progress postfix."""
        m = {k: np.asarray(v, np.float64) for k, v in m.items()}
        for i, mem in enumerate(self.members):
            row = metrics_row({k: float(v[i]) for k, v in m.items() if not (self.saturates[i] and k == "kp_nonpositive")},
                              it, self.cfg, wall_s, dt, mem.name, self.steps_at[i](it))
            mem.rows.append(row)
            if mem.out is not None:
                metrics.append_metrics(mem.out, row, first=(len(mem.rows) == 1))
        if len(self.members) == 1:
            row = self.members[0].rows[-1]
            return dict(steps=f"{row['env_steps']/1e6:.1f}M", sps=f"{row['steps_per_s']/1e3:.0f}k",
                        ep_rew=f"{row['episode_return']:.2f}", ep_len=f"{row['episode_length']:.0f}",
                        vel_err=f"{row['vel_error']:.2f}")
        return dict(sps=f"{len(self.members) * self.cfg.steps_per_iteration / max(dt, 1e-9) / 1e3:.0f}k",
                    vel_err="/".join(f"{float(x):.2f}" for x in m["vel_error"]))

    def save(self, it, s: TrainState):
        for i, mem in enumerate(self.members):
            blind = bool(mem.settings.blind) if mem.settings is not None else False
            extra = {**self.meta, "blind": blind, "started_at_iteration": mem.start_it,
                     **({"arm": mem.arm, "arm_overrides": mem.arm_overrides, "program_arms": self.arms}
                        if mem.arm else {}),
                     **({"resume_overrides": mem.overrides} if mem.overrides else {})}
            checkpoint.save_checkpoint(mem.out, it, self.own(s.params, i), self.own(s.opt_state, i), s.lr[i], s.key[i],
                                       mem.cfg, mem.mode, mem.sizes, extra=extra, env_steps=self.steps_at[i](it))

    def results(self, s: TrainState, it: int, wall: float) -> dict:
        return {k: TrainResult(params=self.own(s.params, i), metrics=mem.rows, out_dir=mem.out, iterations=it,
                               env_steps=self.steps_at[i](it), wall_s=wall)
                for i, (k, mem) in enumerate(zip(self.result_keys, self.members))}


def train_many(policies=paper.POLICIES, env_config: EnvConfig | None = None,
               train_config: TrainConfig | None = None, out_root: str | os.PathLike | None = "data/policies",
               resume: bool = False, progress: bool = True, seeds=None,
               arms: Mapping[str, Mapping[str, Any]] | None = None, override: Sequence[str] = (),
               arm_policies: Mapping[str, Sequence[str]] | None = None,
               on_iteration: Callable[[int, dict], bool] | None = None, *,
               out_dir: str | os.PathLike | None = None, env: Any = None, policy: PolicySettings | None = None) -> dict:
    """Train several policies (e.g. every stiffness mode) side by side in one jitted program.

    Each policy gets ``train_config.num_envs`` envs; actions are padded to the largest mode's size and
    the padded dims masked, so each policy learns exactly what it would alone, while the GPU steps all
    envs in one batch (a bigger batch runs MJX far more efficiently than several processes sharing a
    card). Each policy is written to ``out_root/<name>/seed<seed>/`` in the policy-folder format of
    :mod:`vs_paper.checkpoint` (``out_root=None``: nothing is written). ``policies``: names like ``"PLS"`` or
    ``"PLS_blind"``, or (a grouping defined in a user's script) :class:`~vs_paper.stiffness.StiffnessMode`
    objects or ``(mode, blind)`` pairs. A program of one policy and one seed may name its folder
    (``out_dir``) and train on another ``env`` of the same interface (tests use a toy env; one without
    ``task_for`` runs without tasks). ``train_config.devices`` > 1 splits every policy's envs over that
    many local devices.

    ``policy``: the defaults of every member's own settings (:class:`~vs_paper.policy_settings.PolicySettings`
    without a mode: Kp clipping, the limit term's units), which its name completes with the mode and
    blindness; each member's settings are saved in its folder (``policy.json``).

    ``seeds`` (e.g. ``(1, 2)``): train every policy once per seed in the same program, each member
    exactly as it would be with ``train_config.seed`` set to that seed (same keys, same folder
    ``<name>/seed<N>/``, its own ``train_config.json``). Default: ``(train_config.seed,)``. Returns
    ``{name: TrainResult}`` for one seed, ``{(name, seed): TrainResult}`` for several.

    ``arms`` (e.g. ``{"control": {}, "A": {"reward_params.kp_limit_units": "nm_per_rad"}}``): train every
    policy and seed once per arm, each with the arm's config overrides (see :func:`vs_paper.run_config.arm_configs` for what an
    arm may change), into ``out_root/<arm>/<name>/seed<N>/``; meta.json records the arm and its overrides.
    The results are then keyed ``(arm, name, seed)``. ``arm_policies`` (e.g. ``{"A": ["PLS", "IJS"]}``):
    an arm named there trains only those of ``policies`` (an arm not named: every policy), so that a paired
    comparison on two modes rides along a full run under another arm in one program.

    SIGTERM (e.g. ``kill <pid>`` of a detached job) or SIGINT checkpoints every policy after the current
    iteration and returns, as the time budget does. ``resume=True`` continues each policy from the newest
    checkpoint in its folder with its saved configs (envs restart from a full reset, as the authors' loop
    does after every evaluation): a config given now that differs from them (with the arm's, blindness
    and seed) is a ValueError naming the fields, except the :data:`vs_paper.training.resume.RUN_CONTROL` ones and
    those named in ``override`` (dotted names as ``--set``), which meta.json records
    (``resume_overrides``). ``on_iteration(it, params)``, if given, runs after every iteration (``it``
    counted across resumes, ``params`` keyed as the result: each policy's own, unpadded, params); True
    stops every policy there, with a checkpoint as for the time budget. Its own wall time counts in the
    metrics' ``wall_s``, not in the next ``steps_per_s``.
    """

    cfg = (train_config or TrainConfig()).check()
    base_cfg = env_config or EnvConfig()
    n_dev = _device_count(cfg)
    given_env = env is not None
    combos, spec_of, names, seeds, arm_cfgs = _plan(policies, cfg, base_cfg, policy or PolicySettings(), seeds, arms,
                                                    arm_policies, out_dir is not None or given_env, given_env)
    env, pad, settings, tasks = _program_env(env, combos, spec_of, arm_cfgs, base_cfg, cfg, n_dev)
    tx = make_optimizer(cfg)
    members, starts = _start_members(env, tx, cfg, combos, settings, arm_cfgs, pad, tasks is not None, out_dir, out_root,
                                     resume, override)
    result_keys = [(m.arm, m.name, m.cfg.seed) if arms else m.name if len(seeds) == 1 else (m.name, m.cfg.seed)
                   for m in members]
    prog = _Program(env, tasks, members, cfg, tx, n_dev, {"program": names, "program_seeds": list(seeds)},
                    list(arm_cfgs), result_keys)
    each = None if on_iteration is None else (
        lambda it, s: on_iteration(it, {k: prog.own(s.params, i) for i, k in enumerate(result_keys)}))
    P = len(members)
    state = TrainState(*(_stack([st[j] for st in starts]) for j in range(2)), jnp.stack([st[2] for st in starts]),
                       None, None, jnp.stack([st[3] for st in starts]))
    s, it, wall = loop.drive(state, members[0].start_it, cfg, prog.iterate, prog.record, prog.reset,
                             save=prog.save if members[0].out is not None else None, on_iteration=each,
                             progress=(f"train {members[0].name}" if P == 1 else f"train {P} policies") if progress else None)
    return prog.results(s, it, wall)


def train(policy, env_config: EnvConfig | None = None, train_config: TrainConfig | None = None,
          out_dir: str | os.PathLike | None = None, resume: bool = False, progress: bool = True,
          env: Any = None, on_iteration: Callable[[int, Any], bool] | None = None,
          override: Sequence[str] = ()) -> TrainResult:
    """Train ``policy`` (a mode: a registered name or a :class:`~vs_paper.stiffness.StiffnessMode`; or a
    policy's :class:`~vs_paper.policy_settings.PolicySettings`, e.g. ``PolicySettings("PLS", blind=True)``)
    with PPO into ``out_dir`` (None: nothing written): :func:`train_many` with one member. ``env`` may be
    any env with the same interface (tests use a toy env). ``resume``, ``override``,
    ``on_iteration(it, params)``: as :func:`train_many`'s, with this policy's params."""
    item = policy if isinstance(policy, PolicySettings) else (policy, False)
    each = None if on_iteration is None else (lambda it, params: on_iteration(it, next(iter(params.values()))))
    (result,) = train_many([item], env_config, train_config, out_root=None, resume=resume, progress=progress,
                           override=override, on_iteration=each, out_dir=out_dir, env=env).values()
    return result
