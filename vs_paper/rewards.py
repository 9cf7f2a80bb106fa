"""Reward terms of the paper's reward table (P Table 2; docs/model.md §6), as a registry of pure functions.

Each term maps one env's :class:`RewardInputs` (quantities after the physics step, state t+1) and the
:class:`RewardParams` to an unweighted scalar. Weights live only in the env config
(:data:`DEFAULT_WEIGHTS`); :func:`check_weights` makes env construction fail when weights and
registry keys differ. The total is ``Σ w_i·r_i·dt``, clipped at 0 like the authors' code (docs/model.md §6).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal, Mapping, NamedTuple

import jax
import jax.numpy as jnp

from vs_paper.config import check_choices


class RewardInputs(NamedTuple):
    """One env's state after a control step. Units: m, s, rad, N·m; frames as named."""

    command: jax.Array  # [3] (vx, vy [m/s], ω_z [rad/s]) body frame
    lin_vel_body: jax.Array  # [3] trunk-origin linear velocity, body frame [m/s]
    ang_vel_body: jax.Array  # [3] trunk angular velocity, body frame [rad/s]
    lin_vel_world: jax.Array  # [3] world frame [m/s]
    ang_vel_world: jax.Array  # [3] world frame [rad/s]
    gravity_body: jax.Array  # [3] R^T·(0, 0, −1)
    base_height: jax.Array  # [] trunk z [m]
    joint_pos: jax.Array  # [12] [rad]
    joint_vel: jax.Array  # [12] [rad/s]
    last_joint_vel: jax.Array  # [12] [rad/s] one control step earlier
    torque: jax.Array  # [12] clipped torque of the last physics substep [N·m]
    action: jax.Array  # [12 + k] raw action a_t
    last_action: jax.Array  # [12 + k] a_{t−1}
    target: jax.Array  # [12] soft-limit-clipped joint target [rad]
    target_unclipped: jax.Array  # [12] [rad]
    soft_limits: jax.Array  # [12, 2] [rad]
    kp_raw: jax.Array  # [12] Kp of the action before any clipping [N·m/rad] (fixed modes: their Kp)
    kp_range: jax.Array  # [2] the mode's Kp range [N·m/rad] (fixed modes: [Kp, Kp])
    kp_limit_scale: jax.Array  # [] factor on the Kp excess [N·m/rad] in `limits` (PolicySettings.kp_limit_units)
    default_joint_pos: jax.Array  # [12] [rad]
    foot_pos: jax.Array  # [4, 3] world [m]
    foot_floor_dist: jax.Array  # [4] foot sphere to floor distance (centre height − radius) [m]
    foot_vel: jax.Array  # [4, 3] world linear velocity of the foot centre [m/s]
    foot_contact: jax.Array  # [4] filtered contact (this or last step) as 0/1
    first_contact: jax.Array  # [4] 0/1, foot touched down this step
    air_time: jax.Array  # [4] [s] air time including this step
    com: jax.Array  # [3] whole-robot centre of mass, world [m]
    collision_dist: jax.Array  # [11] floor distance of trunk, hip and thigh spheres [m]
    terminated: jax.Array  # [] 0/1 (not a time-out)
    dt: float  # [s] control step


@dataclass(frozen=True)
class RewardParams:
    """Constants inside the reward terms (not weights)."""

    tracking_sigma: float = 0.25
    """Tracking kernel exp(−err²/σ): σ = 0.25 gives the paper's exp(−4·err²)."""
    base_height_target: float = 0.30
    """[m] h_des (docs/model.md §12 #11)"""
    foot_clearance_target: float = 0.09
    """[m] p_des,z (docs/model.md §12 #7)"""
    air_time_offset: float = 0.1
    """[s] air time below which the air-time term is negative."""
    move_gate: float = 0.1
    """[m/s] the command above which the air-time term counts and air time accrues (paper: ‖cmd‖ > 0.1)"""
    move_gate_rule: Literal["norm", "any"] = "norm"
    """How the command is held against ``move_gate``: "norm" = ‖cmd‖ > move_gate (paper); "any" = any
    |cmd_i| > move_gate (authors' code, with move_gate 0.05; docs/model.md §12 #4)."""
    hip_gate: float = 0.05
    """Any |cmd_i| above this: the hip term counts (authors' code; the paper is silent)"""
    stand_gate: float = 0.05
    """All |cmd_i| below this: standing (stand_still term)"""
    collision_distance: float = 0.05
    """[m] proximity counted as a collision (docs/model.md §6 #17)"""
    foot_slip_height: float = 0.01
    """[m] foot–floor distance below which a foot counts as on the floor"""
    com_squared: bool = True
    """The CoM term as the squared distance (paper); False = the unsquared distance (authors' code, §12 #8)."""
    def __post_init__(self):
        check_choices(self)


def moving(command, p: RewardParams):
    """[] bool: ``command`` ``[3]`` (vx, vy [m/s], ω [rad/s]) counts as "move" for the air-time term and
    its clock (:attr:`RewardParams.move_gate_rule`)."""
    if p.move_gate_rule == "any":
        return jnp.any(jnp.abs(command) > p.move_gate)
    return jnp.linalg.norm(command) > p.move_gate


def _moving(x: RewardInputs, p: RewardParams):
    return moving(x.command, p).astype(jnp.float32)


def tracking_lin_vel(x: RewardInputs, p: RewardParams):
    """Reward tracking of the commanded body-frame xy velocity."""
    err = jnp.sum(jnp.square(x.command[:2] - x.lin_vel_body[:2]))
    return jnp.exp(-err / p.tracking_sigma)


def tracking_ang_vel(x: RewardInputs, p: RewardParams):
    """Reward tracking of the commanded yaw rate."""
    return jnp.exp(-jnp.square(x.command[2] - x.ang_vel_body[2]) / p.tracking_sigma)


def lin_vel_z(x: RewardInputs, p: RewardParams):
    """Penalize vertical base velocity (world frame)."""
    return jnp.square(x.lin_vel_world[2])


def ang_vel_xy(x: RewardInputs, p: RewardParams):
    """Penalize roll and pitch rates (world frame)."""
    return jnp.sum(jnp.square(x.ang_vel_world[:2]))


def orientation(x: RewardInputs, p: RewardParams):
    """Penalize a non-flat base: squared xy part of the projected gravity."""
    return jnp.sum(jnp.square(x.gravity_body[:2]))


def feet_air_time(x: RewardInputs, p: RewardParams):
    """Reward steps longer than the offset: Σ_f (t_air − 0.1) at touch-down, while commanded to move."""
    return jnp.sum((x.air_time - p.air_time_offset) * x.first_contact) * _moving(x, p)


def joint_acc(x: RewardInputs, p: RewardParams):
    """Penalize joint accelerations Σ_j ((q̇_t − q̇_{t−1})/dt)²."""
    return jnp.sum(jnp.square((x.joint_vel - x.last_joint_vel) / x.dt))


def power(x: RewardInputs, p: RewardParams):
    """Penalize mechanical power Σ_j |τ_j|·|q̇_j|."""
    return jnp.sum(jnp.abs(x.torque) * jnp.abs(x.joint_vel))


def power_distribution(x: RewardInputs, p: RewardParams):
    """Penalize uneven power across legs: variance over the 4 legs of per-leg Σ|τ||q̇|."""
    per_leg = jnp.sum((jnp.abs(x.torque) * jnp.abs(x.joint_vel)).reshape(4, 3), axis=1)
    return jnp.var(per_leg)


def foot_slip(x: RewardInputs, p: RewardParams):
    """Penalize horizontal foot speed while the foot is on (or within 1 cm of) the floor, or was last step."""
    on_floor = jnp.maximum(x.foot_contact, (x.foot_floor_dist < p.foot_slip_height).astype(jnp.float32))
    return jnp.sum(jnp.sum(jnp.square(x.foot_vel[:, :2]), axis=1) * on_floor)


def action_rate(x: RewardInputs, p: RewardParams):
    """Penalize action changes Σ (a_t − a_{t−1})² over all action dims."""
    return jnp.sum(jnp.square(x.action - x.last_action))


def foot_clearance(x: RewardInputs, p: RewardParams):
    """Penalize moving feet away from the clearance height: Σ_f (p_des − p_f,z)²·‖v_f,xy‖ (paper)."""
    speed = jnp.linalg.norm(x.foot_vel[:, :2], axis=1)
    return jnp.sum(jnp.square(p.foot_clearance_target - x.foot_pos[:, 2]) * speed)


def com(x: RewardInputs, p: RewardParams):
    """Penalize the CoM leaving the feet centroid: ‖p_com,xy − mean_f p_f,xy‖² (paper's squared form), or
    the unsquared distance [m] where ``p.com_squared`` is False (authors' code)."""
    sq = jnp.sum(jnp.square(x.com[:2] - jnp.mean(x.foot_pos[:, :2], axis=0)))
    return sq if p.com_squared else jnp.sqrt(sq)


def joint_tracking(x: RewardInputs, p: RewardParams):
    """Penalize joint-target tracking error Σ_j (q*_j − q_{t+1,j})²."""
    return jnp.sum(jnp.square(x.target - x.joint_pos))


def base_height(x: RewardInputs, p: RewardParams):
    """Penalize base height away from the target (h_des − h)²."""
    return jnp.square(x.base_height - p.base_height_target)


def hip(x: RewardInputs, p: RewardParams):
    """Reward hips near their default angle while commanded to move: exp(−4·Σ(q_hip − q_hip,def)²)."""
    d = (x.joint_pos - x.default_joint_pos)[0::3]
    commanded = jnp.any(jnp.abs(x.command) > p.hip_gate).astype(jnp.float32)
    return jnp.exp(-4.0 * jnp.sum(jnp.square(d))) * commanded


def collision(x: RewardInputs, p: RewardParams):
    """Penalize trunk, hip and thigh spheres within 5 cm of the floor (count)."""
    return jnp.sum((x.collision_dist < p.collision_distance).astype(jnp.float32))


def termination(x: RewardInputs, p: RewardParams):
    """Penalize early termination (falls, limits), not time-outs."""
    return x.terminated.astype(jnp.float32)


def stand_still(x: RewardInputs, p: RewardParams):
    """Penalize joint motion away from the default pose when commanded to stand."""
    standing = jnp.all(jnp.abs(x.command) < p.stand_gate).astype(jnp.float32)
    return jnp.sum(jnp.abs(x.joint_pos - x.default_joint_pos)) * standing


def limits(x: RewardInputs, p: RewardParams):
    """Penalize unclipped targets beyond the soft limits [rad], plus the unclipped Kp's excess over the
    mode's range [N·m/rad] times ``kp_limit_scale`` (1: the authors' scale; 1/p_gain: ours before)."""
    lo, hi = x.soft_limits[:, 0], x.soft_limits[:, 1]
    q = x.target_unclipped
    pos = jnp.sum(jnp.maximum(lo - q, 0.0) + jnp.maximum(q - hi, 0.0))
    kp = jnp.sum(jnp.maximum(x.kp_range[0] - x.kp_raw, 0.0) + jnp.maximum(x.kp_raw - x.kp_range[1], 0.0))
    return pos + x.kp_limit_scale * kp


#: term name -> function(RewardInputs, RewardParams) -> [] unweighted value
REGISTRY: dict[str, Callable[[RewardInputs, RewardParams], jax.Array]] = {
    f.__name__: f
    for f in (
        tracking_lin_vel, tracking_ang_vel, lin_vel_z, ang_vel_xy, orientation, feet_air_time, joint_acc,
        power, power_distribution, foot_slip, action_rate, foot_clearance, com, joint_tracking,
        base_height, hip, collision, termination, stand_still, limits,
    )
}

#: Paper weights (P Table 2), with docs/model.md §12's choices where paper and code differ; stand_still and
#: limits are the code's extra terms (paper silent).
DEFAULT_WEIGHTS: dict[str, float] = {
    "tracking_lin_vel": 1.5,
    "tracking_ang_vel": 0.8,
    "lin_vel_z": -2.0,
    "ang_vel_xy": -0.05,
    "orientation": -5.0,
    "feet_air_time": 0.2,
    "joint_acc": -2.5e-7,
    "power": -2e-5,
    "power_distribution": -1e-5,
    "foot_slip": -0.1,
    "action_rate": -0.01,
    "foot_clearance": -0.1,
    "com": -1.0,
    "joint_tracking": -0.1,
    "base_height": -0.6,
    "hip": 0.05,
    "collision": -10.0,
    "termination": -10.0,
    "stand_still": -0.5,
    "limits": -0.02,
}


def check_weights(weights: Mapping[str, float]) -> None:
    """Raise unless ``weights`` has exactly one finite weight per registered term (0 disables a term)."""
    unknown = sorted(set(weights) - set(REGISTRY))
    missing = sorted(set(REGISTRY) - set(weights))
    if unknown or missing:
        raise ValueError(
            f"reward weights do not match the registry: unknown terms {unknown}, terms without a weight "
            f"{missing}. Registered terms: {sorted(REGISTRY)} (give 0.0 to switch a term off)."
        )
    bad = [k for k, v in weights.items() if not jnp.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite reward weights for {bad}")


def weighted_terms(x: RewardInputs, weights: Mapping[str, float], params: RewardParams) -> dict[str, jax.Array]:
    """Each term times its weight and dt, by name (terms with weight 0 are skipped)."""
    return {k: w * REGISTRY[k](x, params) * x.dt for k, w in weights.items() if w != 0.0}


def total_reward(terms: Mapping[str, jax.Array], floor: bool = True):
    """Σ of the weighted terms; floored at 0 (and capped at 1e4) like the authors' code when ``floor``."""
    r = sum(terms.values()) if terms else jnp.zeros(())
    return jnp.clip(r, 0.0, 1e4) if floor else r
