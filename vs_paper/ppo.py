"""PPO pieces as pure JAX functions (docs/model.md §9): networks, Gaussian policy, GAE, loss, adaptive lr.

Shapes: T = unroll length, B = number of envs, A = action size, O / P = actor / critic obs size.
Parameters are plain dicts of arrays (``{"actor": ..., "critic": ..., "std": [A]}``), so that they save
to ``.npz`` and export to ONNX without a framework in between.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


# ---- residual MLP (docs/model.md §9.1) ---------------------------------------------------------------------
def _linear_init(key, n_in: int, n_out: int, scale: float = 1.0):
    # PyTorch nn.Linear default: U(±1/sqrt(fan_in)) for weight and bias
    kw, kb = jax.random.split(key)
    bound = 1.0 / np.sqrt(n_in)
    return {
        "w": scale * jax.random.uniform(kw, (n_in, n_out), minval=-bound, maxval=bound),
        "b": scale * jax.random.uniform(kb, (n_out,), minval=-bound, maxval=bound),
    }


def init_mlp(key, n_in: int, n_out: int, hidden: int = 256, n_blocks: int = 2, out_scale: float = 1.0) -> dict:
    """Residual MLP: Linear(in→h)+ELU, ``n_blocks`` × [Linear+ELU, Linear, +skip, ELU], Linear(h→out)."""
    keys = jax.random.split(key, 2 + 2 * n_blocks)
    return {
        "inp": _linear_init(keys[0], n_in, hidden),
        "blocks": [
            {"l1": _linear_init(keys[1 + 2 * i], hidden, hidden), "l2": _linear_init(keys[2 + 2 * i], hidden, hidden)}
            for i in range(n_blocks)
        ],
        "out": _linear_init(keys[-1], hidden, n_out, out_scale),
    }


def _dense(p, x):
    return x @ p["w"] + p["b"]


def apply_mlp(p: dict, x):
    """``x``: ``[..., in]`` -> ``[..., out]`` (no output activation)."""
    h = jax.nn.elu(_dense(p["inp"], x))
    for blk in p["blocks"]:
        y = _dense(blk["l2"], jax.nn.elu(_dense(blk["l1"], h)))
        h = jax.nn.elu(h + y)
    return _dense(p["out"], h)


def init_params(key, obs_size: int, privileged_size: int, action_size: int, hidden: int = 256,
                n_blocks: int = 2, init_std: float = 1.0, actor_out_scale: float = 0.01) -> dict:
    """Actor (tanh mean), critic (linear value) and the state-independent std parameter σ (std = |σ|)."""
    ka, kc = jax.random.split(key)
    return {
        "actor": init_mlp(ka, obs_size, action_size, hidden, n_blocks, out_scale=actor_out_scale),
        "critic": init_mlp(kc, privileged_size, 1, hidden, n_blocks),
        "std": jnp.full((action_size,), init_std, jnp.float32),
    }


def policy_mean(params: dict, obs):
    """Deterministic action tanh(actor(obs)), ``[..., A]`` in [−1, 1] (evaluation and deployment)."""
    return jnp.tanh(apply_mlp(params["actor"], obs))


def value(params: dict, privileged_obs):
    """State value ``[...]``."""
    return apply_mlp(params["critic"], privileged_obs)[..., 0]


# ---- a policy inside a larger (padded) observation and action ----------------------------------------------
# Several stiffness modes run in one program at the largest mode's action size (train_many, the evaluation
# protocols): a policy's own input rows and outputs sit at known indices of the padded network.
def pad_network(net: dict, template: dict, in_idx, out_size: int | None = None) -> dict:
    """``net`` (an actor or critic, :func:`init_mlp`) inside the padded ``template``: input rows ``in_idx``
    and, with ``out_size``, the first ``out_size`` outputs are ``net``'s, the other entries ``template``'s
    (it needs only ``inp.w``, and ``out`` when ``out_size`` is given); hidden layers are ``net``'s."""
    out = {**net, "inp": {"w": template["inp"]["w"].at[in_idx].set(net["inp"]["w"]), "b": net["inp"]["b"]}}
    if out_size is not None:
        out["out"] = {"w": template["out"]["w"].at[:, :out_size].set(net["out"]["w"]),
                      "b": template["out"]["b"].at[:out_size].set(net["out"]["b"])}
    return out


def unpad_network(net: dict, in_idx, out_size: int | None = None) -> dict:
    """Inverse of :func:`pad_network`: the input rows ``in_idx`` and the first ``out_size`` outputs."""
    out = {**net, "inp": {"w": net["inp"]["w"][in_idx], "b": net["inp"]["b"]}}
    if out_size is not None:
        out["out"] = {"w": net["out"]["w"][:, :out_size], "b": net["out"]["b"][:out_size]}
    return out


def pad_params(p: dict, template: dict, obs_idx, priv_idx, action_size: int) -> dict:
    """Policy parameters ``p`` written into the padded ``template`` (:func:`pad_network` for the actor and
    the critic; the first ``action_size`` entries of ``std``)."""
    return {"actor": pad_network(p["actor"], template["actor"], obs_idx, action_size),
            "critic": pad_network(p["critic"], template["critic"], priv_idx),
            "std": template["std"].at[:action_size].set(p["std"])}


def unpad_params(p: dict, obs_idx, priv_idx, action_size: int) -> dict:
    """Inverse of :func:`pad_params`: a policy trained at a padded size cut to its own sizes (see
    ``Go2Env.observation_index``)."""
    return {"actor": unpad_network(p["actor"], obs_idx, action_size), "critic": unpad_network(p["critic"], priv_idx),
            "std": p["std"][:action_size]}


# ``mask`` ([A] 0/1, optional): action dims that exist. Several stiffness modes trained in one program
# share a padded action size; a padded dim is always 0 and counts in no density, entropy or KL.
def _msum(x, mask):
    return jnp.sum(x if mask is None else x * mask, axis=-1)


def log_prob(mean, std, action, mask=None):
    """Diagonal Gaussian log-density summed over the last axis (over ``mask``'s dims)."""
    return _msum(-0.5 * jnp.square((action - mean) / std) - jnp.log(std) - 0.5 * jnp.log(2 * jnp.pi), mask)


def entropy(std, mask=None):
    return _msum(0.5 + 0.5 * jnp.log(2 * jnp.pi) + jnp.log(std), mask)


def kl_gaussian(mean_old, std_old, mean_new, std_new, mask=None):
    """KL(old ‖ new) of diagonal Gaussians, summed over the last axis (over ``mask``'s dims)."""
    return _msum(
        jnp.log(std_new / std_old) + (jnp.square(std_old) + jnp.square(mean_old - mean_new)) / (2 * jnp.square(std_new)) - 0.5,
        mask,
    )


def sample_action(params: dict, obs, key, mask=None):
    """(action, log_prob, mean) for a stochastic step; actions are not clipped (docs/model.md §9.2).

    With ``mask``, masked dims of the action are exactly 0.
    """
    mean = policy_mean(params, obs)
    std = jnp.abs(params["std"]) + 1e-6
    action = mean + std * jax.random.normal(key, mean.shape)
    if mask is not None:
        action = action * mask
    return action, log_prob(mean, std, action, mask), mean


# ---- advantages (docs/model.md §9.3) -----------------------------------------------------------------------
def compute_gae(rewards, values, dones, last_value, gamma: float = 0.99, lam: float = 0.95, truncation=None):
    """Generalized advantage estimation.

    Args:
      rewards, values, dones: float ``[T, B]``; ``dones[t]`` = 1 if the episode ended at step t (its
        next value belongs to a new episode and is not bootstrapped).
      last_value: ``[B]`` value of the observation after the last step.
      truncation: optional ``[T, B]`` time-out flags; those steps get zero advantage and their own value
        as target, so a time-out is neither rewarded nor punished.
    Returns:
      ``(advantages, returns)``, each ``[T, B]``; returns = advantages + values.
    """
    next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
    not_done = 1.0 - dones
    deltas = rewards + gamma * next_values * not_done - values
    if truncation is not None:
        deltas = deltas * (1.0 - truncation)

    def body(carry, x):
        delta, nd = x
        adv = delta + gamma * lam * nd * carry
        return adv, adv

    _, adv = jax.lax.scan(body, jnp.zeros_like(last_value), (deltas, not_done), reverse=True)
    return adv, adv + values


# ---- loss (docs/model.md §9.3) -----------------------------------------------------------------------------
class Batch(NamedTuple):
    obs: jax.Array  # [N, O]
    privileged_obs: jax.Array  # [N, P]
    action: jax.Array  # [N, A]
    log_prob: jax.Array  # [N]
    mean: jax.Array  # [N, A] rollout policy mean
    std: jax.Array  # [A] rollout policy std
    value: jax.Array  # [N] rollout value
    advantage: jax.Array  # [N] (normalized)
    ret: jax.Array  # [N] return target


def ppo_loss(params: dict, batch: Batch, clip: float = 0.2, value_trust_radius: float = 0.2, vf_coef: float = 1.0,
             ent_coef: float = 0.01, mask=None):
    """Clipped surrogate + vf_coef·value loss within ``value_trust_radius`` of the rollout's value −
    ent_coef·entropy. Returns (loss, aux dict).

    ``mask`` ([A], optional): the action dims that exist (see :func:`log_prob`).
    """
    mean = policy_mean(params, batch.obs)
    std = jnp.abs(params["std"]) + 1e-6
    logp = log_prob(mean, std, batch.action, mask)
    ratio = jnp.exp(logp - batch.log_prob)
    surr = -jnp.minimum(ratio * batch.advantage, jnp.clip(ratio, 1 - clip, 1 + clip) * batch.advantage)
    policy_loss = jnp.mean(surr)
    v = value(params, batch.privileged_obs)
    v_trusted = batch.value + jnp.clip(v - batch.value, -value_trust_radius, value_trust_radius)
    value_loss = jnp.mean(jnp.maximum(jnp.square(v - batch.ret), jnp.square(v_trusted - batch.ret)))
    ent = jnp.mean(entropy(std, mask))
    loss = policy_loss + vf_coef * value_loss - ent_coef * ent
    kl = jnp.mean(kl_gaussian(batch.mean, batch.std, mean, std, mask))
    return loss, {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": ent, "kl": kl,
                  "clip_frac": jnp.mean(jnp.abs(ratio - 1) > clip)}


def adapt_lr(lr, kl, desired_kl: float = 0.01, lr_min: float = 1e-5, lr_max: float = 1e-2):
    """KL-adaptive learning rate: /1.5 when KL > 2·target, ×1.5 when 0 < KL < target/2."""
    lr = jnp.where(kl > 2.0 * desired_kl, jnp.maximum(lr_min, lr / 1.5), lr)
    return jnp.where((kl < 0.5 * desired_kl) & (kl > 0.0), jnp.minimum(lr_max, lr * 1.5), lr)


def normalize(x, eps: float = 1e-8):
    return (x - jnp.mean(x)) / (jnp.std(x) + eps)
