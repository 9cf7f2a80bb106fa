"""Domain randomization, action delay, observation noise and pushes (P Table 1; docs/model.md §8, §10.2).

By default all draws are independent per parameter and per episode (docs/model.md §12 #18 recommends this
over the authors' correlated, fixed-per-env draws); ``DomainRandConfig(draw="run", shared_draw=True)`` is
the authors' code. :func:`off` switches every randomization off for evaluation.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import jax
import jax.numpy as jnp


@dataclass(frozen=True)
class DomainRandConfig:
    """Ranges are U(lo, hi); set ``enabled=False`` to switch all of it off (nominal model, no noise)."""

    enabled: bool = True
    """False: nominal model, no gain factors, delay or observation noise."""
    friction: tuple[float, float] = (0.3, 1.25)
    """Sliding friction of every geom (absolute, docs/model.md §12 #16)"""
    gravity_offset: tuple[float, float] = (-1.0, 1.0)
    """[m/s²] added to g_z"""
    payload: tuple[float, float] = (-1.0, 3.0)
    """[kg] added to the trunk"""
    hip_mass: tuple[float, float] = (-0.5, 0.5)
    """[kg] added to each hip body"""
    kp_factor: tuple[float, float] = (0.8, 1.3)
    """Multiplies Kp"""
    kd_factor: tuple[float, float] = (0.5, 1.5)
    """Multiplies Kd"""
    motor_strength: tuple[float, float] = (0.9, 1.1)
    """Multiplies the torque"""
    gain_factors_fixed_only: bool = False
    """True = authors' code (Kp/Kd factors only in P modes)"""
    draw: Literal["episode", "run"] = "episode"
    """When the model parameters and gain factors are drawn. "episode": everything at every reset, auto-resets
    included (ours). "run" (authors' code): friction, gravity and masses once per env for the whole
    training run, the Kp/Kd/motor-strength factors at every full reset of the envs, nothing at an
    auto-reset (docs/model.md §12 #18, #38)."""
    shared_draw: bool = False
    """True = authors' code: friction, gravity offset and payload from one uniform draw u (each lo + u·(hi − lo)),
    so the three are perfectly correlated; False: independent draws."""
    delay_substeps_min: int = 0
    """Action delay d ∈ {min..max} physics substeps of 5 ms, drawn every control step."""
    delay_substeps_max: int = 3
    """Largest action delay [substeps]: 0-15 ms (paper); the authors' code drew {1, 2}."""
    # observation noise half-widths in physical units (U(−n, n)), docs/model.md §4.1
    noise_lin_vel: float = 0.1
    """[m/s] base linear velocity."""
    noise_ang_vel: float = 0.2
    """[rad/s] base angular velocity."""
    noise_gravity: float = 0.05
    """Projected gravity (unit vector components)."""
    noise_joint_pos: float = 0.01
    """[rad] joint positions."""
    noise_joint_vel: float = 1.5
    """[rad/s] joint velocities."""


@dataclass(frozen=True)
class PushConfig:
    """External disturbances. Training: a push every 6 s (50-150 N, 8-15 N·s) plus velocity kicks."""

    enabled: bool = True
    """False: no pushes (kicks are set by kick_interval / kick_vel)."""
    first_step: tuple[int, int] = (300, 300)
    """Control step of the first push, U{lo..hi}"""
    interval: int = 300
    """[steps] between pushes; 0 = a single push per episode"""
    force: tuple[float, float] = (50.0, 150.0)
    """[N] push force magnitude, U(lo, hi)."""
    impulse: tuple[float, float] = (8.0, 15.0)
    """[N·s]; duration = floor(I / F / dt) steps"""
    duration_steps: int = 0
    """> 0: fixed duration instead of the impulse rule (push test: 5 = 0.1 s)"""
    angle: float | None = None
    """[rad] world-frame push direction; None = U(0, 2π)"""
    kick_interval: int = 25
    """[steps] velocity kicks (authors' code; docs/model.md §8.4a); 0 = none"""
    kick_vel: float = 0.2
    """[m/s] added to base xy velocity"""


def off(cfg: DomainRandConfig | None = None) -> DomainRandConfig:
    """The same config with every randomization switched off."""
    return dataclasses.replace(cfg or DomainRandConfig(), enabled=False)


#: Push-test randomization (docs/model.md §10.2): narrow model ranges, noise and delay as in training.
PUSH_TEST_DR = DomainRandConfig(
    friction=(1.0, 1.0), gravity_offset=(-0.1, 0.1), payload=(-0.1, 0.1), hip_mass=(-0.3, 0.3),
    kp_factor=(1.0, 1.0), kd_factor=(1.0, 1.0), motor_strength=(1.0, 1.0),
)
#: Push-test disturbance: one 0.1 s push of 50-300 N at t ∈ [2.5, 3.5] s, no kicks.
PUSH_TEST = PushConfig(first_step=(125, 175), interval=0, force=(50.0, 300.0), duration_steps=5,
                       kick_interval=0, kick_vel=0.0)
NO_PUSHES = PushConfig(enabled=False, kick_interval=0, kick_vel=0.0)


def _u(key, rng: tuple[float, float], shape=()):
    return jax.random.uniform(key, shape, minval=rng[0], maxval=rng[1])


def sample_model_params(key, cfg: DomainRandConfig, nominal: dict) -> dict:
    """One env's randomized physical parameters (nominal values when disabled).

    ``nominal`` holds ``friction`` (floor sliding friction), ``gravity_z`` [m/s²], ``trunk_mass`` and
    ``hip_mass`` ([4]) [kg]. Returns those keys plus ``kp_factor``, ``kd_factor``, ``motor_strength``.
    """
    if not cfg.enabled:
        return {
            "friction": jnp.asarray(nominal["friction"], jnp.float32),
            "gravity_z": jnp.asarray(nominal["gravity_z"], jnp.float32),
            "trunk_mass": jnp.asarray(nominal["trunk_mass"], jnp.float32),
            "hip_mass": jnp.asarray(nominal["hip_mass"], jnp.float32),
            "kp_factor": jnp.float32(1.0), "kd_factor": jnp.float32(1.0), "motor_strength": jnp.float32(1.0),
        }
    k = jax.random.split(key, 7)
    if cfg.shared_draw:  # one u for all three, as the authors' wrapper draws them from one key
        k = k.at[1].set(k[0]).at[2].set(k[0])
    return {
        "friction": _u(k[0], cfg.friction),
        "gravity_z": nominal["gravity_z"] + _u(k[1], cfg.gravity_offset),
        "trunk_mass": nominal["trunk_mass"] + _u(k[2], cfg.payload),
        "hip_mass": jnp.asarray(nominal["hip_mass"]) + _u(k[3], cfg.hip_mass, (4,)),
        "kp_factor": _u(k[4], cfg.kp_factor),
        "kd_factor": _u(k[5], cfg.kd_factor),
        "motor_strength": _u(k[6], cfg.motor_strength),
    }


#: the entries of :func:`sample_model_params` that are the physical model (the rest are gain factors)
MODEL_PARAMS = ("friction", "gravity_z", "trunk_mass", "hip_mass")
#: the mjx.Model fields :func:`apply_model_params` changes per env (MJX's Warp implementation must be able to
#: batch each: :func:`vs_paper.warp_physics.check_batchable`)
MODEL_FIELDS = ("geom_friction", "body_mass", "opt.gravity")


def apply_model_params(sys, params: dict, cfg: DomainRandConfig, trunk_id: int, hip_ids):
    """An mjx.Model with one env's randomized friction, gravity and masses (identity when disabled)."""
    if not cfg.enabled:
        return sys
    friction = sys.geom_friction.at[:, 0].set(params["friction"])
    mass = sys.body_mass.at[trunk_id].set(params["trunk_mass"]).at[hip_ids].set(params["hip_mass"])
    gravity = sys.opt.gravity.at[2].set(params["gravity_z"])
    return sys.tree_replace({"geom_friction": friction, "body_mass": mass, "opt.gravity": gravity})


def sample_delay(key, cfg: DomainRandConfig):
    """Action delay in physics substeps, uniform on {delay_substeps_min..max} (0 when disabled)."""
    if not cfg.enabled or cfg.delay_substeps_max <= 0:
        return jnp.int32(0)
    if not 0 <= cfg.delay_substeps_min <= cfg.delay_substeps_max:
        raise ValueError(f"delay_substeps_min={cfg.delay_substeps_min} must lie in [0, delay_substeps_max="
                         f"{cfg.delay_substeps_max}]")
    return jax.random.randint(key, (), cfg.delay_substeps_min, cfg.delay_substeps_max + 1)


def obs_noise(key, cfg: DomainRandConfig, half_widths) -> jax.Array:
    """Uniform noise ``U(−h, h)`` for the actor observation, ``half_widths`` ``[size]`` in observation units
    (:func:`vs_paper.observation.noise_half_widths`); zero when randomization is disabled."""
    half = jnp.asarray(half_widths, jnp.float32)
    if not cfg.enabled:
        return jnp.zeros(half.shape, jnp.float32)
    return half * jax.random.uniform(key, half.shape, minval=-1.0, maxval=1.0)


def sample_push(key, cfg: PushConfig, dt: float):
    """(force vector [2] [N], duration [steps], magnitude [N], angle [rad]) of one push."""
    k1, k2, k3 = jax.random.split(key, 3)
    mag = _u(k1, cfg.force)
    ang = jnp.float32(cfg.angle) if cfg.angle is not None else _u(k2, (0.0, 2 * jnp.pi))
    if cfg.duration_steps > 0:
        length = jnp.int32(cfg.duration_steps)
    else:
        length = jnp.floor(_u(k3, cfg.impulse) / mag / dt).astype(jnp.int32)
    vec = mag * jnp.stack([jnp.cos(ang), jnp.sin(ang)])
    return vec, length, mag, ang


def sample_first_push_step(key, cfg: PushConfig):
    lo, hi = cfg.first_step
    return jax.random.randint(key, (), lo, hi + 1)
