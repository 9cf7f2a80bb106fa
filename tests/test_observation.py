"""The observation table: the layout every mode had before the table existed, bit for bit."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import jitted

from vs_paper.policy_settings import PolicySettings
from vs_paper import export, go2, observation, stiffness

SIZES = {"P20": 12, "P50": 12, "PJS": 15, "PLS": 16, "IJS": 24, "HJLS": 19}


@pytest.mark.parametrize("mode", list(SIZES))
def test_sizes_and_slices_of_every_mode(mode):
    a = stiffness.get_mode(mode).action_size
    assert a == SIZES[mode]
    assert observation.actor_size(a) == 33 + a + 3 and observation.privileged_size(a) == 11 + 33 + a + 3
    s = observation.slices(a)
    assert [(k, v.start, v.stop) for k, v in s.items()] == [
        ("base_lin_vel", 0, 3), ("base_ang_vel", 3, 6), ("projected_gravity", 6, 9),
        ("joint_pos_minus_default", 9, 21), ("joint_vel", 21, 33), ("last_action", 33, 33 + a),
        ("command", 33 + a, 36 + a)]
    obs, priv = observation.index(a, 24)  # inside an env padded to IJS's 24 actions
    np.testing.assert_array_equal(obs, np.r_[0:33 + a, 57:60])
    np.testing.assert_array_equal(priv, np.r_[0:11, 11 + obs])
    # deploy.json's layout is the same table
    layout = export.deploy_config(mode, 36 + a)["observation"]["layout"]
    assert [(b["name"], b["start"], b["stop"]) for b in layout] == [(k, v.start, v.stop) for k, v in s.items()]


def test_noise_half_widths_in_observation_units():
    from vs_paper.randomization import DomainRandConfig

    h = observation.noise_half_widths(DomainRandConfig(), 16)
    want = np.r_[np.full(3, 0.1 * 2.0), np.full(3, 0.2 * 0.25), np.full(3, 0.05), np.full(12, 0.01),
                 np.full(12, 1.5 * 0.1), np.zeros(16 + 3)].astype(np.float32)
    assert h.dtype == np.float32 and h.tobytes() == want.tobytes()


@pytest.mark.parametrize("blind", [False, True])
def test_observe_matches_the_hand_written_layout(get_env, blind):
    """Go2Env._observe on a moving state equals the concatenation the env wrote before the table."""
    from vs_paper.env import _quat_to_mat

    env = get_env("PLS", "eval")
    reset, step = jitted(env)  # traced once per env for the session: a new jax.jit would compile again
    s = reset(jax.random.PRNGKey(3))
    for k in range(3):
        s = step(s, 0.5 * jax.random.normal(jax.random.PRNGKey(k), (env.action_size,)))
    d, info = s.pipeline_state, dict(s.info, push_applied=jnp.array([30.0, -70.0]))
    task = env.task_for(PolicySettings("PLS", blind=blind))
    got = env._observe(d, info, jax.random.PRNGKey(0), task)
    rot = np.asarray(_quat_to_mat(d.qpos[3:7]))
    v = np.zeros(3, np.float32) if blind else rot.T @ np.asarray(d.qvel[0:3]) * 2.0
    old = np.concatenate([v, np.asarray(d.qvel[3:6]) * 0.25, rot.T @ np.array([0, 0, -1.0], np.float32),
                          np.asarray(d.qpos[7:]) - go2.DEFAULT_JOINT_POS, np.asarray(d.qvel[6:]) * 0.1,
                          np.asarray(info["last_action"]), np.asarray(info["command"]) * 2.0]).astype(np.float32)
    np.testing.assert_allclose(np.asarray(got["state"]), old, rtol=1e-6, atol=1e-6)  # DR off: no noise
    dr = info["dr"]
    priv = np.r_[[float(dr[n]) for n in ("kp_factor", "kd_factor", "motor_strength", "friction", "trunk_mass")],
                 np.asarray(info["contact"], np.float32), [0.3, -0.7], old]
    np.testing.assert_allclose(np.asarray(got["privileged_state"]), priv, rtol=1e-6, atol=1e-6)
