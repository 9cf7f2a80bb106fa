"""The MJX env: every mode steps under jit+vmap; terminations; NaN guard; MJX vs plain MuJoCo."""
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from vs_paper import go2
from vs_paper.env import EnvConfig, make_env

OBS = {"P20": 48, "P50": 48, "PJS": 51, "PLS": 52, "IJS": 60, "HJLS": 55}  # SPEC §4.1
PRIV = {"P20": 59, "P50": 59, "PJS": 62, "PLS": 63, "IJS": 71, "HJLS": 66}  # SPEC §4.2


@pytest.mark.parametrize("mode", list(OBS))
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
    return jax.jit(env.reset)(jax.random.PRNGKey(0)), jax.jit(env.step)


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
