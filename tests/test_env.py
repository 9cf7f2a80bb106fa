"""The MJX env: every mode steps under jit+vmap; terminations; NaN guard; MJX vs plain MuJoCo."""
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import jitted

from vs_paper import go2
from vs_paper.env import EnvConfig, make_env
from vs_paper.policy_settings import PolicySettings

OBS = {"P20": 48, "P50": 48, "PJS": 51, "PLS": 52, "IJS": 60, "HJLS": 55}  # docs/model.md §4.1
PRIV = {"P20": 59, "P50": 59, "PJS": 62, "PLS": 63, "IJS": 71, "HJLS": 66}  # docs/model.md §4.2


# PLS and IJS (the largest action space) by default; the other modes take the same code path and run in
# `make test SLOW=1` (each mode's own env is also compared with the padded one below)
@pytest.mark.parametrize("mode", [m if m in ("PLS", "IJS") else pytest.param(m, marks=pytest.mark.slow) for m in OBS])
def test_every_mode_steps_finite_under_jit_vmap(get_env, mode):
    env = get_env(mode, "train")
    assert env.observation_size == {"state": (OBS[mode],), "privileged_state": (PRIV[mode],)}
    n, steps = 8, 150
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), n))

    def body(s, k):
        a = 1.5 * jax.random.normal(k, (n, env.action_size))  # unclipped, like PPO samples
        s = jax.vmap(env.step)(s, a)
        return s, (s.reward, s.done, s.metrics["nan"])

    state, (r, d, nan) = jax.jit(lambda s, k: jax.lax.scan(body, s, jax.random.split(k, steps)))(
        state, jax.random.PRNGKey(2))
    assert np.isfinite(np.asarray(state.obs["state"])).all()
    assert np.isfinite(np.asarray(state.obs["privileged_state"])).all()
    assert np.isfinite(np.asarray(r)).all() and (np.asarray(r) >= 0).all()  # clipped at 0
    assert np.asarray(d).sum() > 0  # random actions fall: auto-reset exercised
    assert np.isfinite(np.asarray(state.pipeline_state.qpos)).all()


def _one(env):
    reset, step = jitted(env)  # traced once per env for the session, not once per test
    return reset(jax.random.PRNGKey(0)), step


def test_upside_down_terminates(get_env):
    env = get_env("PLS", "eval")
    s, step = _one(env)
    flipped = s.pipeline_state.replace(qpos=s.pipeline_state.qpos.at[3:7].set(jnp.array([0.0, 1.0, 0.0, 0.0])))
    out = step(s.replace(pipeline_state=flipped), jnp.zeros(env.action_size))
    assert float(out.metrics["terminated"]) == 1.0 and float(out.done) == 1.0
    assert float(out.metrics["reward/termination"]) == pytest.approx(-10 * 0.02)
    # auto-reset: the returned state is the new episode's start
    np.testing.assert_allclose(out.pipeline_state.qpos, go2.DEFAULT_QPOS, atol=1e-6)
    assert int(out.info["step"]) == 0


def test_joint_limit_and_penetration_terminate(get_env):
    env = get_env("PLS", "eval")
    s, step = _one(env)
    q = s.pipeline_state.qpos.at[7 + 2].set(-0.5)  # calf beyond its soft limit (-0.93)
    out = step(s.replace(pipeline_state=s.pipeline_state.replace(qpos=q)), jnp.zeros(env.action_size))
    assert float(out.metrics["terminated"]) == 1.0
    q = s.pipeline_state.qpos.at[2].set(0.03)  # trunk sphere below the floor
    out = step(s.replace(pipeline_state=s.pipeline_state.replace(qpos=q)), jnp.zeros(env.action_size))
    assert float(out.metrics["terminated"]) == 1.0
    out = step(s, jnp.zeros(env.action_size))  # standing: no termination
    assert float(out.done) == 0.0


def test_nan_physics_ends_episode_without_poisoning(get_env):
    env = get_env("PLS", "eval")
    s, step = _one(env)
    bad = s.pipeline_state.replace(qvel=s.pipeline_state.qvel.at[8].set(jnp.nan))
    out = step(s.replace(pipeline_state=bad), jnp.zeros(env.action_size))
    assert float(out.metrics["nan"]) == 1.0 and float(out.done) == 1.0
    assert float(out.reward) == 0.0
    assert np.isfinite(np.asarray(out.obs["state"])).all()
    assert np.isfinite(np.asarray(out.pipeline_state.qvel)).all()


def _stiffness_action(env, value):
    a = np.zeros(env.action_size, np.float32)
    a[12] = value  # PLS: the FR leg's stiffness component
    return jnp.asarray(a)


def test_unclipped_kp_reaches_the_pd_law_and_kp_at_or_below_zero_terminates(get_env):
    """saturate_kp=False (the authors' code): Kp below 20 N·m/rad drives the physics and costs the limit
    penalty in N·m/rad; a Kp <= 0 ends the episode with reward 0, the start state and no NaN. The env that
    a program shares (the default policy settings) gives the same steps, bitwise, from the policy's Task
    alone, and a clipping task never reports ``kp_nonpositive``."""
    from vs_paper.env import eval_config

    own = PolicySettings("PLS", saturate_kp=False, kp_limit_units="nm_per_rad")
    env = make_env(own, eval_config())
    s, step = _one(env)
    shared = get_env("PLS", "eval")
    shared_step = jax.jit(shared.step)
    for value in (-1.6, -2.5):
        jax.tree.map(np.testing.assert_array_equal, step(s, _stiffness_action(env, value)),
                     shared_step(s, _stiffness_action(env, value), shared.task_for(own)))
    clipped = shared_step(s, _stiffness_action(env, -2.5), shared.task)
    assert float(clipped.metrics["kp_nonpositive"]) == 0.0 and float(clipped.done) == 0.0

    out = step(s, _stiffness_action(env, -1.6))  # Kp = 40·(1 − 0.8) = 8 on the FR joints
    np.testing.assert_allclose(out.info["kp"][:3], 8.0, rtol=1e-6)
    np.testing.assert_allclose(out.info["kp"][3:], 40.0, rtol=1e-6)
    assert float(out.done) == 0.0 and float(out.metrics["kp_nonpositive"]) == 0.0
    # the FR joints' Kp is 12 below the range: 36 N·m/rad of excess, at weight −0.02 and dt 0.02
    assert float(out.metrics["reward/limits"]) == pytest.approx(-0.02 * 0.02 * 36.0, rel=1e-4)

    out = step(s, _stiffness_action(env, -2.5))  # Kp = −10
    assert float(out.done) == 1.0 and float(out.metrics["terminated"]) == 1.0
    assert float(out.metrics["kp_nonpositive"]) == 1.0 and float(out.metrics["nan"]) == 0.0
    assert float(out.reward) == 0.0
    np.testing.assert_allclose(out.pipeline_state.qpos, go2.DEFAULT_QPOS, atol=1e-6)
    assert np.isfinite(np.asarray(out.obs["state"])).all() and np.isfinite(np.asarray(out.pipeline_state.qvel)).all()


def test_kp_clip_and_limit_units_are_per_task(get_env):
    """The default env clips Kp to [20, 60] and charges the excess per p_gain; a task built from another
    policy's settings (what train_many gives each policy of one program) gets its clip and units."""

    env = get_env("PLS", "eval")
    s, step = _one(env)
    out = step(s, _stiffness_action(env, -2.5))
    np.testing.assert_allclose(out.info["kp"][:3], 20.0, rtol=1e-6)
    assert float(out.done) == 0.0
    assert float(out.metrics["reward/limits"]) == pytest.approx(-0.02 * 0.02 * 3 * 30.0 / 40.0, rel=1e-4)
    task = env.task_for(PolicySettings("PLS", saturate_kp=False, kp_limit_units="nm_per_rad"))
    out = step(s, _stiffness_action(env, -1.6), task)
    np.testing.assert_allclose(out.info["kp"][:3], 8.0, rtol=1e-6)
    assert float(out.metrics["reward/limits"]) == pytest.approx(-0.02 * 0.02 * 36.0, rel=1e-4)
    out = step(s, _stiffness_action(env, -2.5), task)
    assert float(out.done) == 1.0 and float(out.reward) == 0.0


def test_nan_stiffness_action_ends_episode_with_a_finite_state(get_env):
    """The JAX path (docs/model.md §11): stiffness_from_action passes a NaN component through under jit
    (all 12 Kp turn NaN); the physics turns NaN and the NaN guard ends the episode, reward 0, state finite."""
    from vs_paper import stiffness

    env = get_env("PLS", "eval")
    s, step = _one(env)
    a = jnp.zeros(env.action_size).at[13].set(jnp.nan)
    kp, _ = stiffness.stiffness_from_action("PLS", a)
    assert np.isnan(np.asarray(kp)).all()
    out = step(s, a)
    assert float(out.done) == 1.0 and float(out.metrics["nan"]) == 1.0 and float(out.reward) == 0.0
    assert np.isfinite(np.asarray(out.obs["state"])).all()
    assert np.isfinite(np.asarray(out.pipeline_state.qpos)).all()


def test_time_out_is_truncation_not_termination(get_env):
    env = get_env("PLS", "eval")
    s, step = _one(env)
    s = s.replace(info={**s.info, "step": jnp.int32(env.config.episode_length - 1)})
    out = step(s, jnp.zeros(env.action_size))
    assert float(out.done) == 1.0 and float(out.info["truncation"]) == 1.0
    assert float(out.metrics["terminated"]) == 0.0


def test_bad_config_errors():
    with pytest.raises(ValueError, match="unknown stiffness mode"):
        make_env("PXX")
    with pytest.raises(ValueError, match="unknown terms \\['typo'\\]"):
        make_env("PLS", EnvConfig(reward_weights={**EnvConfig().reward_weights, "typo": 1.0}))


def test_mjx_matches_plain_mujoco(get_env):
    """Same model, same actions, same PD law at 200 Hz: MJX and the C simulator agree."""
    env = get_env("PLS", "eval")
    s, step = _one(env)
    rng = np.random.default_rng(0)
    actions = 0.3 * rng.standard_normal((10, env.action_size)).astype(np.float32)
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = go2.DEFAULT_QPOS
    from vs_paper import control, stiffness

    for a in actions:
        s = step(s, jnp.asarray(a))
        q_t = np.asarray(control.joint_targets(a))
        kp, kd = (np.asarray(x) for x in stiffness.stiffness_from_action("PLS", a))
        for _ in range(go2.N_SUBSTEPS):
            tau = np.clip(kp * (q_t - d.qpos[7:]) - kd * d.qvel[6:], -go2.TORQUE_LIMITS, go2.TORQUE_LIMITS)
            d.ctrl[:12] = tau
            mujoco.mj_step(m, d)
        np.testing.assert_allclose(np.asarray(s.info["torque"]), d.ctrl[:12], atol=0.05, rtol=0.02)
    np.testing.assert_allclose(np.asarray(s.pipeline_state.qpos), d.qpos, atol=2e-3)
    np.testing.assert_allclose(np.asarray(s.pipeline_state.qvel), d.qvel, atol=5e-2)



def test_dense_jacobian_is_the_same_physics():
    """EnvConfig.jacobian="dense" changes only how MJX lays out the mass matrix: 100 physics steps of the
    robot driven by a PD law towards a crouch agree with the MJCF's sparse layout to float rounding."""
    from mujoco import mjx

    out = {}
    for jac in ("mjcf", "dense"):
        env = make_env("PLS", EnvConfig(jacobian=jac))
        want = mujoco.mjtJacobian.mjJAC_SPARSE if jac == "mjcf" else mujoco.mjtJacobian.mjJAC_DENSE
        assert env.mj_model.opt.jacobian == want and env.sys.opt.jacobian == want
        target = jnp.asarray(go2.DEFAULT_QPOS[7:]) + 0.3 * jnp.tile(jnp.array([0.0, 1.0, -1.0]), 4)

        def substep(_, d, m=env.sys):
            tau = 40.0 * (target - d.qpos[7:]) - 1.0 * d.qvel[6:]
            return mjx.step(m, d.replace(ctrl=jnp.zeros(m.nu).at[:12].set(tau)))

        d = jax.jit(lambda d: jax.lax.fori_loop(0, 100, substep, d))(env._init_data)
        out[jac] = np.asarray(d.qpos)
    assert np.abs(out["mjcf"][7:] - go2.DEFAULT_QPOS[7:]).max() > 0.1  # it moved: not a trivial comparison
    np.testing.assert_allclose(out["dense"], out["mjcf"], atol=1e-4)
    with pytest.raises(ValueError, match="valid choices"):
        EnvConfig(jacobian="Dense")

def test_foot_velocity_matches_mujoco(get_env):
    env = get_env("PLS", "eval")
    s, _ = _one(env)
    qvel = np.zeros(18, np.float32)
    qvel[:6] = [0.3, -0.2, 0.1, 0.5, -0.4, 0.7]
    qvel[6:] = np.linspace(-1, 1, 12)
    from mujoco import mjx

    data = jax.jit(mjx.forward)(env.sys, s.pipeline_state.replace(qvel=jnp.asarray(qvel)))
    k = env._kinematics(data)
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = go2.DEFAULT_QPOS, qvel
    mujoco.mj_forward(m, d)
    for i, b in enumerate(go2.FOOT_BODIES):
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(b).id, res, 0)
        np.testing.assert_allclose(np.asarray(k["foot_vel"][i]), res[3:], atol=1e-4)
    np.testing.assert_allclose(np.asarray(k["v_body"]), d.xmat[1].reshape(3, 3).T @ qvel[:3], atol=1e-5)


def test_body_velocity_is_the_world_velocity_in_the_trunk_frame(get_env):
    env = get_env("PLS", "eval")
    s, _ = _one(env)
    yaw = np.pi / 2  # trunk turned 90 deg left: world +x is the trunk's -y
    qpos = np.asarray(s.pipeline_state.qpos).copy()
    qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    qvel = np.zeros(18, np.float32)
    qvel[:3] = [1.0, 0.0, 0.2]
    data = s.pipeline_state.replace(qpos=jnp.asarray(qpos), qvel=jnp.asarray(qvel))
    np.testing.assert_allclose(np.asarray(env.body_velocity(data)), [0.0, -1.0, 0.2], atol=1e-6)


def test_with_command_sets_the_command_and_its_observation(get_env):
    env = get_env("PLS", "eval")
    s, step = _one(env)
    cmd = jnp.array([0.4, -0.3, 0.2])
    s2 = jax.jit(env.with_command)(s, cmd)
    np.testing.assert_array_equal(np.asarray(s2.info["command"]), np.asarray(cmd))
    obs = np.asarray(s2.obs["state"])
    np.testing.assert_allclose(obs[-3:], 2.0 * np.asarray(cmd), rtol=1e-6)  # command x OBS_SCALES
    np.testing.assert_array_equal(obs[:-3], np.asarray(s.obs["state"])[:-3])  # the rest: as reset left it
    assert not np.allclose(np.asarray(s.obs["state"])[-3:], obs[-3:])  # reset had drawn another command
    assert jax.tree.all(jax.tree.map(lambda a, b: np.array_equal(a, b), s.pipeline_state, s2.pipeline_state))
    s3 = step(s2, jnp.zeros(env.action_size))  # the next step acts on it (no resampling before 5 s)
    np.testing.assert_array_equal(np.asarray(s3.info["command"]), np.asarray(cmd))


@pytest.mark.slow
def test_brax_training_wrappers_run_the_env():
    from brax.envs.wrappers import training

    env = make_env("PLS", dataclasses.replace(EnvConfig(), auto_reset=False))
    wrapped = training.wrap(env, episode_length=20, action_repeat=1)
    s = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 4))
    step = jax.jit(wrapped.step)
    for _ in range(25):  # past the 20-step episode: brax's EpisodeWrapper truncates, AutoReset restarts
        s = step(s, jnp.zeros((4, env.action_size)))
    assert s.obs["state"].shape == (4, env.obs_size)
    assert np.isfinite(np.asarray(s.obs["privileged_state"])).all()
    assert int(s.info["steps"][0]) == 5


def test_padded_env_and_tasks_match_each_mode_alone(get_env):
    """One env padded to 24 actions steps P20, HJLS and a blind PLS side by side (vmap over tasks) exactly
    as each mode's own env does; junk in the padded action dims changes nothing."""
    big = make_env("PLS", EnvConfig(), action_size=24)
    names = [("P20", False), ("HJLS", False), ("PLS", True)]
    tasks = jax.tree.map(lambda *x: jnp.stack(x), *[big.task_for(PolicySettings(m, blind=b)) for m, b in names])
    keys = jax.random.split(jax.random.PRNGKey(4), 3)
    acts = 0.8 * jax.random.normal(jax.random.PRNGKey(5), (6, 3, 24))
    reset = jax.jit(jax.vmap(big.reset))
    step = jax.jit(jax.vmap(big.step))
    s = reset(keys, tasks)
    for t in range(6):
        s = step(s, acts[t], tasks)
    for i, (m, blind) in enumerate(names):
        own = get_env(m, "train") if not blind else make_env(PolicySettings(m, blind=True), EnvConfig())
        n = own.action_size
        own_reset, own_step = jitted(own)
        so = own_reset(keys[i])
        for t in range(6):
            so = own_step(so, acts[t, i, :n])
        np.testing.assert_allclose(s.pipeline_state.qpos[i], so.pipeline_state.qpos, atol=1e-5)
        np.testing.assert_allclose(s.reward[i], so.reward, rtol=1e-5, atol=1e-7)
        obs = np.asarray(s.obs["state"][i])
        np.testing.assert_allclose(np.concatenate([obs[:33 + n], obs[-3:]]), so.obs["state"], atol=1e-5)
        assert np.all(obs[33 + n:-3] == 0.0)  # padded last-action dims stay 0
        if blind:
            assert np.all(obs[:3] == 0.0)


def test_auto_reset_keeps_the_command(get_env):
    env = get_env("PLS", "train")
    s, step = _one(env)
    flipped = s.pipeline_state.replace(qpos=s.pipeline_state.qpos.at[3:7].set(jnp.array([0.0, 1.0, 0.0, 0.0])))
    out = step(s.replace(pipeline_state=flipped), jnp.zeros(env.action_size))
    assert float(out.done) == 1.0 and int(out.info["step"]) == 0
    np.testing.assert_array_equal(out.info["command"], s.info["command"])


def test_velocity_kick_at_step_zero(get_env):
    env = get_env("PLS", "train")
    s, step = _one(env)
    s1 = step(s, jnp.zeros(env.action_size))  # step 0: kicked by 0.2 m/s
    s2 = step(s1, jnp.zeros(env.action_size))  # step 1: not kicked
    v1 = float(jnp.linalg.norm(s1.pipeline_state.qvel[0:2]))
    v2 = float(jnp.linalg.norm(s2.pipeline_state.qvel[0:2]))
    assert 0.15 < v1 < 0.25
    assert abs(v2 - v1) < 0.1


@pytest.mark.parametrize("delay", [pytest.param(0, marks=pytest.mark.slow), 3])
def test_action_delay_holds_the_previous_push_force(delay):
    """With a 15 ms delay the previous step's push force acts for 3 of the 4 substeps (docs/model.md §8.3)."""
    from vs_paper import randomization as R

    dr = dataclasses.replace(R.off(), enabled=True, delay_substeps_min=delay, delay_substeps_max=max(delay, 1),
                             friction=(1.0, 1.0), gravity_offset=(0.0, 0.0), payload=(0.0, 0.0), hip_mass=(0.0, 0.0),
                             kp_factor=(1.0, 1.0), kd_factor=(1.0, 1.0), motor_strength=(1.0, 1.0))
    if delay == 0:
        dr = dataclasses.replace(dr, delay_substeps_max=0)
    env = make_env("PLS", EnvConfig(domain_rand=dr, push=R.NO_PUSHES))
    s, step = _one(env)
    a = jnp.zeros(env.action_size)
    pushed = step(s.replace(info={**s.info, "last_push": jnp.array([150.0, 0.0])}), a)
    calm = step(s, a)
    dv = float(pushed.pipeline_state.qvel[0] - calm.pipeline_state.qvel[0])
    mass = float(np.sum(env.mj_model.body_mass))
    expect = 150.0 * delay * go2.PHYSICS_DT / mass if delay else 0.0
    assert dv == pytest.approx(expect, rel=0.2, abs=2e-3)
