"""The observation layout (docs/model.md §4): one table from which the env builds, noises and sizes its
observations, training pads them for several modes and export writes ``deploy.json``'s layout.

The actor observation is :data:`ACTOR`'s blocks in order, each ``physical value × scale``, clipped to
±:data:`CLIP`, plus noise ``U(−n, n) × scale`` where ``n`` is the block's DomainRandConfig field. The
critic observation is :data:`PRIVILEGED`'s blocks followed by the actor observation without noise.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class Block(NamedTuple):
    """One contiguous block of an observation vector."""

    name: str
    size: int | None  # entries; None = the action size (the previous action)
    scale: float  # the observation holds physical value × scale
    noise: str | None  # DomainRandConfig field with the noise half-width in physical units; None = no noise
    units: str  # of the physical value
    note: str  # what it is, and where a robot gets it


ACTOR: tuple[Block, ...] = (
    Block("base_lin_vel", 3, 2.0, "noise_lin_vel", "m/s",
          "body frame, trunk origin (needs a state estimator on hardware)"),
    Block("base_ang_vel", 3, 0.25, "noise_ang_vel", "rad/s", "IMU gyroscope, body frame"),
    Block("projected_gravity", 3, 1.0, "noise_gravity", "-", "R(q_imu)^T (0, 0, -1), IMU quaternion (w, x, y, z)"),
    Block("joint_pos_minus_default", 12, 1.0, "noise_joint_pos", "rad", "motor q - default_joint_pos, joint_order"),
    Block("joint_vel", 12, 0.1, "noise_joint_vel", "rad/s", "motor dq, joint_order"),
    Block("last_action", None, 1.0, None, "-", "previous raw network output (zeros at start)"),
    Block("command", 3, 2.0, None, "m/s, m/s, rad/s", "vx, vy, yaw rate in the body frame"),
)
#: what a blind policy (PolicySettings.blind) sees as zeros, without noise
BLIND_BLOCK = "base_lin_vel"
CLIP = 100.0

#: the critic's extra blocks, before the noise-free actor observation; values are given already scaled
PRIVILEGED: tuple[Block, ...] = (
    Block("dr_params", 5, 1.0, None, "-, -, -, -, kg",
          "Kp factor, Kd factor, motor strength, floor friction, trunk mass (with payload)"),
    Block("foot_contact", 4, 1.0, None, "0/1", "filtered foot contact (this or the last step)"),
    Block("push_force", 2, 0.01, None, "N", "world-frame push force x, y currently applied, divided by 100"),
)


def block_size(b: Block, action_size: int) -> int:
    return action_size if b.size is None else b.size


def slices(action_size: int, blocks=ACTOR) -> dict[str, slice]:
    """``{block name: slice}`` of an observation for a policy with ``action_size`` actions."""
    out, i = {}, 0
    for b in blocks:
        n = block_size(b, action_size)
        out[b.name] = slice(i, i + n)
        i += n
    return out


def actor_size(action_size: int) -> int:
    return sum(block_size(b, action_size) for b in ACTOR)


def privileged_size(action_size: int) -> int:
    return sum(block_size(b, action_size) for b in PRIVILEGED) + actor_size(action_size)


def index(action_size: int, padded_action_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of a policy with ``action_size`` actions inside the observations of an env padded to
    ``padded_action_size``: ``(actor [actor_size(action_size)], critic [privileged_size(action_size)])``;
    the padded previous-action entries are left out."""
    own, pad = slices(action_size), slices(padded_action_size)
    obs = np.concatenate([np.arange(pad[b.name].start, pad[b.name].start + (own[b.name].stop - own[b.name].start))
                          for b in ACTOR])
    extra = sum(block_size(b, 0) for b in PRIVILEGED)
    return obs, np.r_[0:extra, extra + obs]


def build(values: dict, blind) -> jnp.ndarray:
    """The actor observation ``[actor_size]`` (before noise) from physical ``values`` by block name;
    ``blind`` (a bool array): :data:`BLIND_BLOCK` is zeroed."""
    parts = []
    for b in ACTOR:
        v = values[b.name] if b.scale == 1.0 else values[b.name] * b.scale
        parts.append(jnp.where(blind, 0.0, v) if b.name == BLIND_BLOCK else v)
    return jnp.clip(jnp.concatenate(parts), -CLIP, CLIP)


def build_privileged(values: dict, obs) -> jnp.ndarray:
    """The critic observation: :data:`PRIVILEGED`'s ``values`` (already scaled) then ``obs`` (noise-free)."""
    return jnp.concatenate([values[b.name] for b in PRIVILEGED] + [obs])


def noise_half_widths(domain_rand, action_size: int) -> np.ndarray:
    """``[actor_size]`` float32 noise half-width of each entry in observation units (half-width × scale)."""
    return np.concatenate([np.full(block_size(b, action_size),
                                   getattr(domain_rand, b.noise) * b.scale if b.noise else 0.0, np.float32)
                           for b in ACTOR])
