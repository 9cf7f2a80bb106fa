"""One PPO iteration as a jittable function (rollout, GAE, minibatch updates; docs/model.md §9.3), and
what the training loops built on it carry from iteration to iteration, record and return.

Layering: below train and many, which both drive it through :func:`vs_paper.training.loop.drive`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from vs_paper import ppo
from vs_paper.config import TrainConfig


def start_carry(env_state, cfg: TrainConfig) -> tuple:
    """The per-env carry ``ep`` that :func:`make_iteration`'s ``iteration`` takes after a full reset to
    ``env_state`` (``[..., num_envs]`` leaves): ``(episode return, episode length)`` so far, both 0, and
    with ``critic_input="stale"`` the critic's input, frozen at this reset's privileged observation."""
    priv = env_state.obs["privileged_state"]
    zero = jnp.zeros(priv.shape[:-1])
    # a copy: the iteration donates env_state's buffers, and the carry must not share one
    return (zero, zero, jnp.copy(priv)) if cfg.critic_input == "stale" else (zero, zero)


def make_iteration(env, cfg: TrainConfig, tx):
    """Return ``iteration(params, opt_state, lr, env_state, ep, key, task) -> (..., metrics)`` (jit it).

    ``ep``: the per-env carry of :func:`start_carry`. ``task``: the env's :class:`~vs_paper.env.Task`
    (stiffness mode as arrays), or None for an env without tasks. vmap ``iteration`` over stacked params,
    states and tasks to train several policies in one program.
    """
    T, B = cfg.unroll_length, cfg.num_envs
    n = T * B
    if n % cfg.num_minibatches:
        raise ValueError(f"num_envs·unroll_length = {n} is not divisible by num_minibatches={cfg.num_minibatches}")
    stale = cfg.critic_input == "stale"

    def critic_obs(state, ep):
        return ep[2] if stale else state.obs["privileged_state"]

    def rollout(params, env_state, ep, key, task):
        if task is None:
            step_fn, mask = jax.vmap(env.step), None
        else:
            step_fn, mask = jax.vmap(lambda s, a: env.step(s, a, task)), task.mode.act_mask

        def one(carry, k):
            state, ep = carry
            ep_ret, ep_len, *rest = ep
            obs, priv = state.obs["state"], critic_obs(state, ep)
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
            return (nxt, (ep_ret, ep_len, *rest)), out

        (state, ep), traj = jax.lax.scan(one, (env_state, tuple(ep)), jax.random.split(key, T))
        return state, ep, traj

    def iteration(params, opt_state, lr, env_state, ep, key, task=None):
        mask = None if task is None else task.mode.act_mask
        k_roll, k_perm = jax.random.split(key)
        env_state, ep, tr = rollout(params, env_state, ep, k_roll, task)
        last_v = ppo.value(params, critic_obs(env_state, ep))
        adv, ret = ppo.compute_gae(tr["reward"], tr["value"], tr["done"], last_v, cfg.gamma, cfg.gae_lambda,
                                   truncation=tr["trunc"])
        def flat(x):
            return x.reshape((n,) + x.shape[2:])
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
                params, batch, cfg.clip, cfg.value_trust_radius, cfg.vf_coef, cfg.ent_coef, mask)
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
                 lr=lr, std=_mean_std(params["std"], mask), floored_reward_frac=jnp.mean(tr["reward"] <= 0.0))
        return params, opt_state, lr, env_state, ep, m

    return iteration


def _mean_std(std, mask=None):
    """[] the policy's mean action std over its own action dims (``mask`` [A]: 1 where a dim exists; the
    padded dims of a program of several modes keep their initial std and would pull the mean towards it)."""
    s = jnp.abs(std)
    return jnp.mean(s) if mask is None else jnp.sum(s * mask) / jnp.maximum(jnp.sum(mask), 1.0)


def make_optimizer(cfg: TrainConfig):
    # lr is applied outside optax so the KL rule can change it per minibatch
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.scale_by_adam())


class TrainState(NamedTuple):
    """What the loop carries from one iteration to the next (for train_many: each stacked over policies)."""
    params: Any
    opt_state: Any
    lr: Any
    env_state: Any
    ep: Any  # the per-env carry of start_carry: (episode return, episode length) so far[, stale critic input]
    key: Any


@dataclass
class TrainResult:
    params: dict
    metrics: list[dict]
    out_dir: Path | None
    iterations: int
    env_steps: int
    wall_s: float


def env_steps_counter(cfg: TrainConfig, start_it: int, rows: list[dict]):
    """``steps(it)``: env steps done by the end of iteration ``it`` of a run that starts (or resumes) at
    ``start_it`` with the metrics ``rows`` kept so far. The count goes on from the last kept row's, because
    a resume may change the batch (``--set num_envs=...``): iterations times today's batch would rewrite
    the run's history. Without such a row (a fresh run) it is ``start_it`` iterations of today's batch."""
    spi = cfg.steps_per_iteration
    last = rows[-1] if rows else None
    base = int(last["env_steps"]) if last is not None and int(last["iteration"]) == start_it else start_it * spi
    return lambda it: base + (it - start_it) * spi


def metrics_row(m: dict, it: int, cfg: TrainConfig, wall_s: float, dt: float, name: str, env_steps: int) -> dict:
    """One metrics.csv row: an iteration's metrics plus its counters (``env_steps`` so far, see
    :func:`env_steps_counter`); raises on a non-finite loss or reward."""
    m.update(iteration=it, env_steps=env_steps, wall_s=wall_s,
             steps_per_s=cfg.steps_per_iteration / max(dt, 1e-9))
    if not all(math.isfinite(m[k]) for k in ("loss", "reward_per_step")):
        raise FloatingPointError(f"{name}: non-finite loss or reward at iteration {it}: {m}. Lower the learning "
                                 "rate or check the env for NaNs (metric 'nan').")
    return m
