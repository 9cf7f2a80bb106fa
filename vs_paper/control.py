"""Low-level control: action -> joint targets, and the PD torque law run at the physics rate (docs/model.md §3)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from vs_paper.go2 import DEFAULT_JOINT_POS, NUM_JOINTS, SOFT_LIMITS, TORQUE_LIMITS

ACTION_SCALE = 0.5  # [rad] per unit action
HIP_SCALE = 0.6  # extra factor on the hip (abduction) joints
#: [12] per-joint scale from action to target offset [rad]
TARGET_SCALE = (ACTION_SCALE * np.array([HIP_SCALE, 1.0, 1.0] * 4, np.float32)).astype(np.float32)


def unclipped_targets(action):
    """Joint targets before clipping, ``[..., 12]`` [rad]: q_default + 0.5·a·s (s = 0.6 hips, 1 else)."""
    return DEFAULT_JOINT_POS + action[..., :NUM_JOINTS] * TARGET_SCALE


def joint_targets(action, clip: bool = True):
    """Joint-position targets ``[..., 12]`` [rad] from a raw action ``[..., 12 + k]``.

    Clipped to the soft joint limits in simulation (docs/model.md §3.1); the hardware loop does not clip.
    """
    q = unclipped_targets(action)
    return jnp.clip(q, SOFT_LIMITS[:, 0], SOFT_LIMITS[:, 1]) if clip else q


def pd_torque(q_target, q, qd, kp, kd, motor_strength=1.0):
    """PD torque τ = clip(ms·(Kp(q* − q) − Kd q̇), ±τ_max), all ``[..., 12]``; τ in [N·m]."""
    tau = kp * (q_target - q) - kd * qd
    return jnp.clip(tau * motor_strength, -TORQUE_LIMITS, TORQUE_LIMITS)
