"""Go2 variable-stiffness joystick env in MJX with the brax ``Env`` interface (docs/model.md §3-§8).

``make_env(mode, config)`` returns an env whose ``reset(rng)`` / ``step(state, action)`` are pure,
jit- and vmap-able functions of a single env (vmap them for a batch). Observations are a dict:
``"state"`` = actor observation (docs/model.md §4.1), ``"privileged_state"`` = critic observation (§4.2).

Auto-reset (default on): when an episode terminates (fall, joint limit, floor penetration, physics
NaN) or times out (20 s), ``step`` returns ``done = 1`` with that step's reward and the *new* episode's
first observation, like brax's ``AutoResetWrapper``. ``state.info["truncation"]`` marks time-outs.
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Literal, Mapping, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import control, go2, observation, policy_settings, randomization, rewards, stiffness, warp_physics
from vs_paper.config import check_choices
from vs_paper.policy_settings import PolicySettings

logging.getLogger("mujoco").setLevel(logging.ERROR)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines the task and that every policy of one training program shares (each
    policy's own settings: :class:`~vs_paper.policy_settings.PolicySettings`). Change with
    ``dataclasses.replace``."""

    reward_weights: Mapping[str, float] = field(default_factory=lambda: dict(rewards.DEFAULT_WEIGHTS))
    """Reward term name -> weight, one per term of :data:`vs_paper.rewards.REGISTRY` (0 switches a term off)."""
    reward_params: rewards.RewardParams = rewards.RewardParams()
    """Constants inside the reward terms."""
    floor_reward: bool = True
    """Floor the per-step total reward at 0 (authors' code; docs/model.md §6)."""
    domain_rand: randomization.DomainRandConfig = randomization.DomainRandConfig()
    """Model ranges, gain factors, action delay and observation noise."""
    push: randomization.PushConfig = randomization.PushConfig()
    """Pushes and velocity kicks."""
    command_range: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0))
    """(lo, hi) of the sampled command: vx, vy [m/s], yaw rate [rad/s]."""
    command: tuple[float, float, float] | None = None
    """Fixed command (vx, vy [m/s], yaw rate [rad/s]) for evaluation; None = sampled from command_range."""
    command_zero_share: float = 0.0
    """[0, 1] share of the sampled commands that are (0, 0, 0): standing (ours, docs/model.md §12 #40, after
    MuJoCo Playground's Go1 joystick, which draws 0.1). 0 = the paper's distribution, the same draws as before."""
    command_zero_below: float = 0.0
    """[m/s] a sampled command whose planar speed ‖(vx, vy)‖ is below this gets vx = vy = 0, its yaw rate kept
    (ours, docs/model.md §12 #40, after legged_gym's 0.2). 0 = the paper's distribution, the same draws as before."""
    command_interval: int = 250
    """[steps] between command resamples (5 s, paper)."""
    episode_length: int = 1000
    """[steps] 20 s, then time-out."""
    contacts: go2.Contacts = "feet"
    """"feet": only the feet collide, the other spheres are analytic floor distances; "all": every sphere collides."""
    auto_reset: bool = True
    """Start a new episode inside ``step`` when one ends (brax AutoResetWrapper semantics)."""
    solver_iterations: int | None = None
    """MJX Newton iterations; None = the MJCF's (6, authors' code)."""
    ls_iterations: int | None = None
    """MJX line-search iterations; None = the MJCF's (6)."""
    jacobian: Literal["mjcf", "dense", "sparse"] = "mjcf"
    """Layout of the mass matrix and Jacobians MJX computes with; "mjcf" = the MJCF's ("sparse", authors'
    code). "dense" is the same physics up to float rounding (MJX's own choice on GPUs for nv < 60)."""
    physics_impl: Literal["jax", "warp"] = "jax"
    """MJX's implementation of the physics: "jax" (MJX in JAX, everything so far) or "warp" (MJX's MuJoCo Warp
    kernels, :mod:`vs_paper.warp_physics`: needs warp-lang and a CUDA GPU, and the env the number of envs
    one program steps, ``make_env(..., worlds=N)``). The same model and solver either way; evaluation
    (:func:`eval_config`) always runs "jax"."""

    def __post_init__(self):
        check_choices(self)
        share, below = self.command_zero_share, self.command_zero_below
        if not (isinstance(share, (int, float)) and 0.0 <= share <= 1.0):
            raise ValueError(f"EnvConfig.command_zero_share={share!r}: want a share in [0, 1] (0 = off)")
        if not (isinstance(below, (int, float)) and 0.0 <= below < float("inf")):
            raise ValueError(f"EnvConfig.command_zero_below={below!r}: want a speed in m/s >= 0 (0 = off)")


class Task(NamedTuple):
    """A policy's :class:`~vs_paper.policy_settings.PolicySettings` as arrays: what may differ between
    policies that one program steps side by side (vmap over tasks).

    Built by :meth:`Go2Env.task_for`; ``env.step(state, action, task)`` with the env's own task by default.
    """

    mode: stiffness.ModeParams  # the stiffness mode as arrays, padded to the env's action size
    blind: jax.Array  # [] 1.0: the base linear velocity observation is zeroed
    saturate_kp: jax.Array  # [] 1.0: Kp saturated at the mode's range; 0.0: unbounded, Kp <= 0 terminates
    kp_limit_scale: jax.Array  # [] factor on the Kp excess [N·m/rad] in the limits term


try:  # brax's State when brax is installed, so brax's wrappers accept our states unchanged
    go2.import_mjx()  # first, quietly: brax imports mujoco.mjx, which prints a notice about warp
    from brax.envs.base import State
except ImportError:  # e.g. a GPU machine with jax only: the same fields, as a plain pytree

    @jax.tree_util.register_dataclass
    @dataclass
    class State:
        pipeline_state: object
        obs: object
        reward: jax.Array
        done: jax.Array
        metrics: dict = field(default_factory=dict)
        info: dict = field(default_factory=dict)

        def replace(self, **changes):
            return dataclasses.replace(self, **changes)


#: the engines of the physics substeps (Go2Env's ``physics``)
PHYSICS = ("mjx", "c")


class Go2Env:
    """Unitree Go2 velocity-tracking env with a stiffness mode. Use :func:`make_env`."""

    def __init__(self, policy: str | stiffness.StiffnessMode | PolicySettings, config: EnvConfig | None = None,
                 action_size: int | None = None, physics: str = "mjx", worlds: int | None = None):
        """``policy``: a stiffness mode (with the default :class:`PolicySettings`) or a policy's settings,
        the env's own task. ``action_size``: pad actions (and the last-action observation) to this size, so that tasks of
        several modes (:meth:`task_for`) run in one program; default the mode's own size. ``physics``: the
        engine of the physics substeps, ``"mjx"`` (training) or ``"c"`` (MuJoCo C batch-stepped from inside
        the jitted program, :mod:`vs_paper.cphysics`: the evaluation's engine on a CPU); everything else is
        the same JAX code either way. ``worlds``: with ``config.physics_impl="warp"`` (only), the number of
        envs one program steps (all policies' together), which MJX's Warp contact buffer is sized for."""
        from mujoco import mjx

        if physics not in PHYSICS:
            raise ValueError(f"physics={physics!r}; valid choices: {PHYSICS}")
        warp = config is not None and config.physics_impl == "warp"
        if warp:
            _check_warp(physics, worlds)
        elif worlds is not None:
            raise ValueError(f"worlds={worlds!r} sizes MJX's Warp buffers: give it only with EnvConfig.physics_impl='warp'")

        self.policy = policy_settings.of(policy)
        self.mode = stiffness.get_mode(self.policy.mode)
        self._action_size = int(action_size or self.mode.action_size)
        self.config = config = config or EnvConfig()
        rewards.check_weights(config.reward_weights)
        self._weights = {k: float(v) for k, v in config.reward_weights.items()}
        if len(config.command_range) != 3:
            raise ValueError("command_range needs three (lo, hi) pairs: vx, vy, yaw rate")

        self.mj_model = go2.load_model(contacts=config.contacts)
        m = self.mj_model
        if config.solver_iterations is not None:
            m.opt.iterations = int(config.solver_iterations)
        if config.ls_iterations is not None:
            m.opt.ls_iterations = int(config.ls_iterations)
        if config.jacobian != "mjcf":
            import mujoco

            m.opt.jacobian = {"dense": mujoco.mjtJacobian.mjJAC_DENSE, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}[config.jacobian]
        if not warp:
            self.sys = mjx.put_model(m)
        self.physics = physics
        #: the MuJoCo C engine (:class:`~vs_paper.cphysics.CPhysics`) where ``physics="c"``, else None
        self.c_physics = None
        if physics == "c":
            from vs_paper.cphysics import CPhysics

            self.c_physics = CPhysics.shared(m)
        self._trunk = int(go2.ids(m, "body", [go2.TRUNK_BODY])[0])
        self._hips = jnp.asarray(go2.ids(m, "body", go2.HIP_BODIES))
        self._foot_bodies = jnp.asarray(go2.ids(m, "body", go2.FOOT_BODIES))
        self._foot_sites = jnp.asarray(go2.ids(m, "site", go2.FOOT_SITES))
        self._term_geoms = jnp.asarray(go2.ids(m, "geom", go2.TERMINATION_GEOMS))
        self._coll_geoms = jnp.asarray(go2.ids(m, "geom", go2.COLLISION_PENALTY_GEOMS))
        self._geom_radius = jnp.asarray(m.geom_size[:, 0])
        floor = int(go2.ids(m, "geom", ["floor"])[0])
        self._nominal = {
            "friction": float(m.geom_friction[floor, 0]),
            "gravity_z": float(m.opt.gravity[2]),
            "trunk_mass": float(m.body_mass[self._trunk]),
            "hip_mass": np.asarray(m.body_mass[np.asarray(self._hips)], np.float32),
        }
        import mujoco

        # the start state (default pose, at rest) from the C simulator: identical to mjx.forward and
        # free, where compiling mjx.forward costs seconds on a CPU
        d = mujoco.MjData(m)
        d.qpos[:] = go2.DEFAULT_QPOS
        mujoco.mj_forward(m, d)
        if warp:
            self.sys, self._init_data = warp_physics.put(m, d, worlds)
            self._subtree = go2.subtree_matrix(m)
        else:
            self._init_data = mjx.put_data(m, d)
        self._warp = warp
        self._mjx_step = mjx.step
        self.dt = go2.CTRL_DT
        self.obs_size = observation.actor_size(self._action_size)
        self.privileged_size = observation.privileged_size(self._action_size)
        self._obs_noise = observation.noise_half_widths(config.domain_rand, self._action_size)
        self.task = self.task_for(self.policy)

    def observation_index(self, action_size: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices of a policy with ``action_size`` actions inside this env's (padded) observations:
        ``(actor [obs], critic [privileged])``; the padded last-action dims are left out."""
        return observation.index(action_size, self._action_size)

    def task_for(self, policy: str | stiffness.StiffnessMode | PolicySettings) -> Task:
        """The :class:`Task` of a policy's settings (a mode: its default settings) at this env's action size."""
        p = policy_settings.of(policy)
        mp = stiffness.mode_params(p.mode, self._action_size)
        scale = 1.0 if p.kp_limit_units == "nm_per_rad" else 1.0 / float(mp.p_gain)
        return Task(mode=mp, blind=jnp.float32(bool(p.blind)), saturate_kp=jnp.float32(bool(p.saturate_kp)),
                    kp_limit_scale=jnp.float32(scale))

    # ---- brax Env interface -------------------------------------------------------------------
    @property
    def observation_size(self):
        return {"state": (self.obs_size,), "privileged_state": (self.privileged_size,)}

    @property
    def action_size(self) -> int:
        return self._action_size

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def unwrapped(self):
        return self

    @property
    def draws_per_run(self) -> bool:
        """True where the model parameters are drawn once per env for a whole run (``domain_rand.draw ==
        "run"``): a trainer then hands each env's last ``info["dr"]`` to :meth:`reset` at a full reset."""
        return self.config.domain_rand.enabled and self.config.domain_rand.draw == "run"

    def reset(self, rng, task: Task | None = None, run_draws: dict | None = None):
        """Start an episode at the default pose (docs/model.md §7). ``rng``: a PRNG key; ``task``: default the
        env's. ``run_draws``: this env's ``info["dr"]`` before a full reset, whose model parameters
        (:data:`~vs_paper.randomization.MODEL_PARAMS`) the new episode keeps where :attr:`draws_per_run`
        (its gain factors are drawn anew, as the authors' full reset does)."""
        info = self._episode_info(rng)
        if run_draws is not None and self.draws_per_run:
            info["dr"] = {**info["dr"], **{k: run_draws[k] for k in randomization.MODEL_PARAMS}}
        data = self._init_data
        obs = self._observe(data, info, jax.random.fold_in(rng, 7), task)
        zero = jnp.zeros(())
        metrics = {f"reward/{k}": zero for k, w in self._weights.items() if w != 0.0}
        metrics.update({k: zero for k in ("terminated", "truncated", "nan", "vel_error", "kp_nonpositive")})
        return State(pipeline_state=data, obs=obs, reward=zero, done=zero, metrics=metrics, info=info)

    def step(self, state, action, task: Task | None = None):
        """Advance one control step (4 physics substeps, PD at 200 Hz). ``action``: ``[action_size]``."""
        cfg = self.config
        task = self.task if task is None else task
        mp = task.mode
        info = dict(state.info)
        rng, k_delay, k_noise, k_push, k_kick, k_cmd, k_reset = jax.random.split(info["rng"], 7)
        action = jnp.asarray(action, jnp.float32) * mp.act_mask  # padded dims (several modes) are 0
        last_action = info["last_action"]
        step_idx = info["step"]

        push_vec, push_left, info = self._push_schedule(info, step_idx, k_push)
        ctrl_push = jnp.where(push_left > 0, push_vec, jnp.zeros(2))
        data, new_cmd, kp_raw, nan, bad_kp = self._physics(state.pipeline_state, action, last_action, ctrl_push,
                                                          info, task, k_delay)
        nan = nan | bad_kp  # the step is void either way: start state, reward 0, terminated
        data = self._kick(data, step_idx, k_kick)
        step_idx = step_idx + 1

        k = self._kinematics(data)
        contact, filt, first, air = self._foot_contacts(k, info)
        terminated = self._termination(k, data, nan)
        x = self._reward_inputs(k, data, info, action, last_action, new_cmd, kp_raw, task, filt, first, air,
                                terminated)
        terms, reward = self._reward(x, nan)

        truncated = (step_idx >= cfg.episode_length) & ~terminated
        info.update(
            rng=rng, step=step_idx, last_action=action, last_qvel=data.qvel[6:], last_push=ctrl_push,
            air_time=air * ~filt, last_contact=contact, push_applied=ctrl_push, contact=filt,
            kp=new_cmd[1], torque=data.ctrl[:12],
        )
        vel_error = jnp.linalg.norm(info["command"][:2] - k["v_body"][:2])  # against this step's command
        resample = (step_idx % cfg.command_interval == 0) & (cfg.command is None)
        info["command"] = jnp.where(resample, self._sample_command(k_cmd), info["command"])
        done = terminated | truncated
        info["truncation"] = truncated.astype(jnp.float32)

        metrics = {f"reward/{n}": v for n, v in terms.items()}
        metrics.update(
            terminated=terminated.astype(jnp.float32), truncated=truncated.astype(jnp.float32),
            nan=(nan & ~bad_kp).astype(jnp.float32), vel_error=vel_error,
            kp_nonpositive=bad_kp.astype(jnp.float32),  # always 0 where the task saturates Kp
        )
        if cfg.auto_reset:
            info, data = self._auto_reset(info, data, done, k_reset)
        obs = self._observe(data, info, k_noise, task)
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done.astype(jnp.float32),
                             metrics=metrics, info=info)

    # ---- the steps of step() ---------------------------------------------------------------------
    def _physics(self, data0, action, last_action, ctrl_push, info, task: Task, key):
        """The physics substeps of one control step under the action delay, with this episode's DR model.

        Returns ``(data, (target [12] [rad], Kp [12], Kd [12]) of ``action``, raw Kp [12] of ``action``
        [N·m/rad], nan [] bool, bad_kp [] bool)``. A physics NaN, or (a task with Kp unbounded) a Kp ≤ 0 in the
        substeps' gains, puts the robot back at the start state (the step then terminates)."""
        cfg = self.config
        sys = randomization.apply_model_params(self.sys, info["dr"], cfg.domain_rand, self._trunk, self._hips)
        if self._warp and cfg.domain_rand.enabled:
            sys = warp_physics.with_subtree_mass(sys, self._subtree)
        # the delay holds the whole previous action for the first substeps: targets, gains and push force
        delay = randomization.sample_delay(key, cfg.domain_rand)
        *new_gains, kp_raw = self._control_terms(action, info["dr"], task)
        *old_gains, _ = self._control_terms(last_action, info["dr"], task)
        new_cmd, old_cmd = (*new_gains, ctrl_push), (*old_gains, info["last_push"])
        data = self._substeps(sys, data0, old_cmd, new_cmd, delay, info["dr"]["motor_strength"])

        nan = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
        if self._warp:  # a full Warp buffer lost contacts: as void as a NaN
            nan = nan | warp_physics.overflowed(data)
        bad_kp = (task.saturate_kp == 0) & (jnp.any(new_cmd[1] <= 0) | jnp.any(old_cmd[1] <= 0))
        data = self._select(nan | bad_kp, self._init_data, data)
        return data, new_cmd[:3], kp_raw, nan, bad_kp

    def _substeps(self, sys, data, old_cmd, new_cmd, delay, motor_strength):
        """``go2.N_SUBSTEPS`` physics steps of model ``sys`` from ``data``, the PD law at every one: the first
        ``delay`` with ``old_cmd``, the rest with ``new_cmd`` (each (target [12] [rad], Kp [12], Kd [12],
        push force [2] [N])). MJX, or MuJoCo C where the env was made with ``physics="c"``."""
        if self.physics == "c":
            return self.c_physics.substeps(sys, data, old_cmd, new_cmd, delay, motor_strength)

        def substep(k, data):
            use_old = k < delay
            q_t, kp, kd, push = [jnp.where(use_old, o, n) for o, n in zip(old_cmd, new_cmd)]
            tau = control.pd_torque(q_t, data.qpos[7:], data.qvel[6:], kp, kd, motor_strength)
            return self._mjx_step(sys, data.replace(ctrl=jnp.concatenate([tau, push])))

        return jax.lax.fori_loop(0, go2.N_SUBSTEPS, substep, data)

    def _kick(self, data, step_idx, key):
        """Velocity kicks (authors' code) at steps 0, 25, 50, ... of an episode; added after the physics
        step, so the next observation sees them."""
        pc = self.config.push
        if not (pc.enabled and pc.kick_interval > 0 and pc.kick_vel > 0):
            return data
        ang = jax.random.uniform(key, (), maxval=2 * jnp.pi)
        kick = (step_idx % pc.kick_interval == 0) * pc.kick_vel * jnp.stack([jnp.cos(ang), jnp.sin(ang)])
        return data.replace(qvel=data.qvel.at[0:2].add(kick))

    def _foot_contacts(self, k: dict, info):
        """``(contact, filtered contact, first contact, air time [s])``, each ``[4]``: a foot is in contact
        within 1 mm of the floor; filtered = this or the last step; air time counts only while moving."""
        contact = k["foot_dist"] < 1e-3
        filt = contact | info["last_contact"]
        first = (info["air_time"] > 0) & filt
        air = info["air_time"] + self.dt * rewards.moving(info["command"], self.config.reward_params)
        return contact, filt, first, air

    def _termination(self, k: dict, data, nan):
        """[] bool: upside down, a joint beyond its soft limit, a trunk/hip sphere below the floor, or NaN."""
        q = data.qpos[7:]
        return (
            (k["up_z"] < 0)
            | jnp.any(q < go2.SOFT_LIMITS[:, 0]) | jnp.any(q > go2.SOFT_LIMITS[:, 1])
            | jnp.any(k["geom_dist"][self._term_geoms] < 0)
            | nan
        )

    def _reward_inputs(self, k: dict, data, info, action, last_action, cmd, kp_raw, task: Task, filt, first, air,
                       terminated) -> rewards.RewardInputs:
        """The :class:`~vs_paper.rewards.RewardInputs` of this step (state t+1; ``cmd`` = the action's
        (target, Kp, Kd), ``kp_raw`` its Kp before saturating [N·m/rad])."""
        return rewards.RewardInputs(
            command=info["command"], lin_vel_body=k["v_body"], ang_vel_body=k["w_body"],
            lin_vel_world=k["v_world"], ang_vel_world=k["w_world"], gravity_body=k["g_body"],
            base_height=data.qpos[2], joint_pos=data.qpos[7:], joint_vel=data.qvel[6:], last_joint_vel=info["last_qvel"],
            torque=data.ctrl[:12], action=action, last_action=last_action,
            target=cmd[0], target_unclipped=control.unclipped_targets(action),
            soft_limits=jnp.asarray(go2.SOFT_LIMITS), kp_raw=kp_raw, kp_range=task.mode.kp_range,
            kp_limit_scale=task.kp_limit_scale,
            default_joint_pos=jnp.asarray(go2.DEFAULT_JOINT_POS), foot_pos=k["foot_pos"],
            foot_floor_dist=k["foot_dist"], foot_vel=k["foot_vel"],
            foot_contact=filt.astype(jnp.float32), first_contact=first.astype(jnp.float32), air_time=air,
            com=k["com"], collision_dist=k["geom_dist"][self._coll_geoms], terminated=terminated.astype(jnp.float32),
            dt=self.dt,
        )

    def _reward(self, x: rewards.RewardInputs, nan):
        """``(weighted terms by name, total)``; all zero on a physics NaN."""
        terms = rewards.weighted_terms(x, self._weights, self.config.reward_params)
        terms = {n: jnp.where(nan, 0.0, v) for n, v in terms.items()}
        return terms, jnp.where(nan, 0.0, rewards.total_reward(terms, self.config.floor_reward))

    def _auto_reset(self, info, data, done, key):
        """Where ``done``: a new episode's info and start state. Diagnostics of the step that just ended and
        the command survive (the authors' auto-reset does not resample it), and so does the randomization
        where :attr:`draws_per_run`; everything else restarts."""
        new = self._episode_info(key)
        kept = ("push_applied", "contact", "kp", "torque", "truncation", "command") + (("dr",) if self.draws_per_run else ())
        for n in kept:
            new[n] = info[n]
        info = jax.tree.map(lambda a, b: jnp.where(done, a, b), new, info)
        data = self._select(done, self._init_data, data)
        return info, data

    def _select(self, cond, a, b):
        """Physics state ``a`` where ``cond`` [] bool, else ``b`` (Warp's: :func:`vs_paper.warp_physics.select`)."""
        if self._warp:
            return warp_physics.select(cond, a, b)
        return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)

    # ---- evaluation helpers (public: protocols use these instead of the private pieces below) ----
    def body_velocity(self, data) -> jax.Array:
        """Base linear velocity ``[3]`` [m/s] in the trunk frame (what the actor observes, unscaled and
        noise-free) of one env's pipeline state ``data``."""
        return self._kinematics(data)["v_body"]

    def with_command(self, state, command, key=None, task: Task | None = None):
        """One env ``state`` with ``info["command"]`` set to ``command`` ``[3]`` (vx, vy [m/s], ω [rad/s])
        and its observations recomputed to show it; ``key``: PRNG key of the observation noise (none
        when DR is off; default ``PRNGKey(0)``); ``task``: default the env's. The physics state is
        untouched. Set a command this way right after ``reset``: later steps keep it when
        ``config.command`` is fixed (evaluation)."""
        key = jax.random.PRNGKey(0) if key is None else key
        info = {**state.info, "command": jnp.asarray(command, jnp.float32)}
        return state.replace(info=info, obs=self._observe(state.pipeline_state, info, key, task))

    # ---- pieces ---------------------------------------------------------------------------------
    def _sample_command(self, key):
        c = self.config
        if c.command is not None:
            return jnp.asarray(c.command, jnp.float32)
        lo = jnp.array([r[0] for r in c.command_range])
        hi = jnp.array([r[1] for r in c.command_range])
        cmd = jax.random.uniform(key, (3,), minval=lo, maxval=hi)
        if c.command_zero_share > 0 or c.command_zero_below > 0:  # off: the paper's draws, and the same program
            cmd = zero_commands(cmd, jax.random.fold_in(key, 1), c.command_zero_share, c.command_zero_below)
        return cmd

    def _episode_info(self, rng) -> dict:
        k = jax.random.split(rng, 6)
        pc = self.config.push
        vec, length, mag, ang = randomization.sample_push(k[3], pc, self.dt)
        a = self._action_size
        return {
            "rng": k[0],
            "command": self._sample_command(k[1]),
            "dr": randomization.sample_model_params(k[2], self.config.domain_rand, self._nominal),
            "step": jnp.int32(0),
            "last_action": jnp.zeros(a),
            "last_push": jnp.zeros(2),  # [N] push force of the previous control step (action delay)
            "last_qvel": jnp.zeros(12),
            "air_time": jnp.zeros(4),
            "last_contact": jnp.zeros(4, bool),
            "contact": jnp.zeros(4, bool),
            "push_at": randomization.sample_first_push_step(k[4], pc) if pc.enabled else jnp.int32(-1),
            "push_vec": vec, "push_len": length, "push_left": jnp.int32(0),
            "push_mag": mag, "push_angle": ang, "push_applied": jnp.zeros(2),
            "kp": jnp.zeros(12), "torque": jnp.zeros(12),
            "truncation": jnp.zeros(()),
        }

    def _push_schedule(self, info, step_idx, key):
        """Start a push at ``push_at``; in periodic mode draw the next one. Returns (vec, steps left, info)."""
        pc = self.config.push
        if not pc.enabled:
            return jnp.zeros(2), jnp.int32(0), info
        start = step_idx == info["push_at"]
        info = dict(info)
        if pc.interval > 0:
            vec, length, mag, ang = randomization.sample_push(key, pc, self.dt)
            info["push_vec"] = jnp.where(start, vec, info["push_vec"])
            info["push_len"] = jnp.where(start, length, info["push_len"])
            info["push_mag"] = jnp.where(start, mag, info["push_mag"])
            info["push_angle"] = jnp.where(start, ang, info["push_angle"])
            info["push_at"] = jnp.where(start, info["push_at"] + pc.interval, info["push_at"])
        left = jnp.where(start, info["push_len"], info["push_left"])
        info["push_left"] = jnp.maximum(left - 1, 0)
        return info["push_vec"], left, info

    def _control_terms(self, action, dr, task: Task):
        """(clipped target [12] [rad], Kp [12], Kd [12] with DR gain factors, raw Kp [12] [N·m/rad]) for an action."""
        mp = task.mode
        q_t = control.joint_targets(action)
        raw = stiffness.raw_kp_params(mp, action)
        kp, kd = stiffness.gains_from_raw(mp, raw, task.saturate_kp)
        dcfg = self.config.domain_rand
        if dcfg.enabled:
            apply = (mp.variable == 0) | (not dcfg.gain_factors_fixed_only)
            kp = jnp.where(apply, kp * dr["kp_factor"], kp)
            kd = jnp.where(apply, kd * dr["kd_factor"], kd)
        return q_t, kp, kd, raw

    def _kinematics(self, data) -> dict:
        # [3, 3] body -> world from the current quaternion: after mjx.step, xmat still holds the
        # orientation before the last substep's integration (5 ms old), where an IMU reads the current one
        rot = _quat_to_mat(data.qpos[3:7])
        v_world = data.qvel[0:3]  # free joint: world-frame velocity of the trunk origin
        w_body = data.qvel[3:6]  # free joint: body-frame angular velocity
        com = data.subtree_com[self._trunk]
        cvel = data.cvel[self._foot_bodies]  # [4, 6] (angular, linear at the subtree CoM)
        foot_vel = cvel[:, 3:] + jnp.cross(cvel[:, :3], data.xpos[self._foot_bodies] - com)
        foot_pos = data.site_xpos[self._foot_sites]
        geom_dist = data.geom_xpos[:, 2] - self._geom_radius  # plane z = 0: centre height − radius
        return {
            "v_world": v_world, "v_body": rot.T @ v_world, "w_body": w_body, "w_world": rot @ w_body,
            "g_body": rot.T @ jnp.array([0.0, 0.0, -1.0]), "up_z": rot[2, 2], "com": com,
            "foot_pos": foot_pos, "foot_vel": foot_vel, "foot_dist": foot_pos[:, 2] - go2.FOOT_RADIUS,
            "geom_dist": geom_dist,
        }

    def _observe(self, data, info, key, task: Task | None = None) -> dict:
        task = self.task if task is None else task
        blind = task.blind > 0
        k = self._kinematics(data)
        obs = observation.build({  # physical values by block of observation.ACTOR
            "base_lin_vel": k["v_body"], "base_ang_vel": k["w_body"], "projected_gravity": k["g_body"],
            "joint_pos_minus_default": data.qpos[7:] - go2.DEFAULT_JOINT_POS, "joint_vel": data.qvel[6:],
            "last_action": info["last_action"], "command": info["command"],
        }, blind)
        dr = info["dr"]
        priv = observation.build_privileged({
            "dr_params": jnp.stack([dr["kp_factor"], dr["kd_factor"], dr["motor_strength"], dr["friction"],
                                    dr["trunk_mass"]]),
            "foot_contact": info["contact"].astype(jnp.float32), "push_force": info["push_applied"] / 100.0,
        }, obs)
        noise = randomization.obs_noise(key, self.config.domain_rand, self._obs_noise)
        s = observation.slices(self._action_size)[observation.BLIND_BLOCK]
        noise = noise.at[s].set(jnp.where(blind, 0.0, noise[s]))
        return {"state": obs + noise, "privileged_state": priv}


def zero_commands(command, key, zero_share: float, zero_below: float):
    """A sampled ``command`` ``[3]`` (vx, vy [m/s], ω [rad/s]) with standing and slow walking made explicit
    (docs/model.md §12 #40): ``(0, 0, 0)`` with probability ``zero_share`` (one Bernoulli draw from ``key``),
    else vx = vy = 0 where ‖(vx, vy)‖ < ``zero_below`` [m/s], ω kept. Returns ``[3]``; jit- and vmap-able.

    Why: drawn uniformly from [−1, 1]³, a command is almost never still or slow (‖(vx, vy)‖ < 0.2 m/s in
    3 % of draws, exactly 0 never), and the committed policies fall at 0.1 m/s or standing (issue 45)."""
    stand = jax.random.bernoulli(key, zero_share)
    slow = jnp.linalg.norm(command[:2]) < zero_below
    cmd = command.at[:2].set(jnp.where(slow, 0.0, command[:2]))
    return jnp.where(stand, jnp.zeros_like(cmd), cmd)


def _quat_to_mat(q):
    """Rotation matrix ``[3, 3]`` of a unit quaternion ``[4]`` (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def make_env(policy: str | stiffness.StiffnessMode | PolicySettings = "PLS", config: EnvConfig | None = None,
             action_size: int | None = None, physics: str = "mjx", worlds: int | None = None) -> Go2Env:
    """Build the env for a stiffness mode (name from :data:`vs_paper.stiffness.MODES`) or a policy's
    :class:`~vs_paper.policy_settings.PolicySettings`; ``action_size`` pads actions so that tasks of several
    modes run in one program (:meth:`Go2Env.task_for`); ``physics``: ``"mjx"`` or ``"c"``; ``worlds``: the
    envs of one program, with ``physics_impl="warp"`` (:class:`Go2Env`)."""
    return Go2Env(policy, config, action_size, physics, worlds)


def _check_warp(physics: str, worlds) -> None:
    """Raise unless an env may step MJX's Warp physics: the MJX engine, ``worlds`` given, Warp available, and
    every per-env randomized model field batchable."""
    if physics != "mjx":
        raise ValueError(f"EnvConfig.physics_impl='warp' is an implementation of MJX: physics={physics!r} has its own")
    if not (isinstance(worlds, int) and not isinstance(worlds, bool) and worlds >= 1):
        raise ValueError(f"EnvConfig.physics_impl='warp' needs make_env(..., worlds=N), N >= 1 the envs one program "
                         f"steps (MJX's Warp contact buffer is one for all of them); got worlds={worlds!r}")
    warp_physics.check_available()
    warp_physics.check_batchable(randomization.MODEL_FIELDS + (warp_physics.SUBTREE_MASS,))


def eval_config(config: EnvConfig | None = None, **changes) -> EnvConfig:
    """``config`` with randomization and pushes off (docs/model.md §10: evaluation), and the training's zero
    and small commands off (a protocol sets its own commands, so that every policy shares its program), then
    ``changes`` applied."""
    c = config or EnvConfig()
    c = dataclasses.replace(c, domain_rand=randomization.off(c.domain_rand), push=randomization.NO_PUSHES,
                            command_zero_share=0.0, command_zero_below=0.0, physics_impl="jax")
    return dataclasses.replace(c, **changes)
