"""Export: ONNX parity with the JAX policy, deploy.json round trip, SDK joint order, sim2sim steps."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import export, go2, ppo, sim2sim, stiffness
from vs_paper.train import TrainConfig, save_checkpoint


@pytest.fixture(scope="module", params=["PLS", "HJLS", "P20"])
def exported(request, tmp_path_factory, get_env):
    mode = request.param
    env = get_env(mode, "eval")
    params = ppo.init_params(jax.random.PRNGKey(3), env.obs_size, env.privileged_size, env.action_size,
                             actor_out_scale=1.0)  # non-trivial outputs
    pol_dir = tmp_path_factory.mktemp(f"pol_{mode}")
    from vs_paper.train import _write_json, config_to_dict

    _write_json(pol_dir / "env_config.json", config_to_dict(env.config))
    _write_json(pol_dir / "train_config.json", config_to_dict(TrainConfig()))
    import optax

    save_checkpoint(pol_dir, 1, params, optax.adam(1e-3).init(params), jnp.float32(1e-3), jax.random.PRNGKey(0),
                    TrainConfig(), mode, env)
    out = tmp_path_factory.mktemp(f"exp_{mode}")
    cfg = export.export_policy(pol_dir, out)
    return mode, env, params, out, cfg


def _recorded_obs(env, params, n_envs=100, steps=100):
    """10⁴ observations recorded from the env driven by the (noisy) policy itself."""
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(5), n_envs))

    def body(s, k):
        a, _, _ = ppo.sample_action(params, s.obs["state"], k)
        s = jax.vmap(env.step)(s, a)
        return s, s.obs["state"]

    _, obs = jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(jax.random.PRNGKey(6), steps)))(s)
    return np.asarray(obs).reshape(-1, env.obs_size)


def test_onnx_matches_jax_policy(exported):
    mode, env, params, out, _ = exported
    pol = export.DeployedPolicy(out)
    obs = _recorded_obs(env, params)
    assert obs.shape[0] == 10_000
    ref = np.asarray(ppo.policy_mean(params, jnp.asarray(obs)))
    got = pol.session.run(["action"], {"obs": obs})[0]
    assert np.max(np.abs(got - ref)) <= 1e-5
    # the graph applies the observation clip itself
    wild = np.full((2, env.obs_size), 500.0, np.float32)
    wild[1] *= -1
    np.testing.assert_allclose(pol.session.run(["action"], {"obs": wild})[0],
                               np.asarray(ppo.policy_mean(params, jnp.clip(jnp.asarray(wild), -100, 100))), atol=1e-4)


def test_deploy_json_round_trip_gives_same_gains_and_targets(exported):
    mode, env, params, out, cfg = exported
    pol = export.DeployedPolicy(out)
    a = np.random.default_rng(1).uniform(-1, 1, (50, env.action_size)).astype(np.float32)
    from vs_paper import control

    for row in a:
        q, kp, kd = pol.gains_and_targets(row)
        kp_ref, kd_ref = stiffness.stiffness_from_action(mode, row)
        np.testing.assert_allclose(q, control.joint_targets(row), atol=1e-6)
        np.testing.assert_allclose(kp, kp_ref, rtol=1e-5)
        np.testing.assert_allclose(kd, kd_ref, rtol=1e-5)
    assert cfg["observation"]["size"] == env.obs_size
    assert json.loads((out / "deploy.json").read_text())["joint_order"] == list(go2.JOINT_NAMES)


def test_obs_built_from_deploy_json_matches_env(exported):
    mode, env, params, out, _ = exported
    pol = export.DeployedPolicy(out)
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    s = jax.jit(env.step)(s, jnp.asarray(np.linspace(-0.5, 0.5, env.action_size), jnp.float32))
    d = s.pipeline_state
    rot = np.asarray(d.xmat[1])
    pol.last_action = np.asarray(s.info["last_action"])
    parts = {"base_lin_vel": rot.T @ np.asarray(d.qvel[:3]), "base_ang_vel": np.asarray(d.qvel[3:6]),
             "projected_gravity": rot.T @ np.array([0, 0, -1.0]),
             "joint_pos_minus_default": np.asarray(d.qpos[7:]) - go2.DEFAULT_JOINT_POS,
             "joint_vel": np.asarray(d.qvel[6:]), "command": np.asarray(s.info["command"])}
    np.testing.assert_allclose(pol.build_obs(parts), np.asarray(s.obs["state"]), atol=1e-5)


def test_sdk_order_mapping_on_hand_made_vector():
    v = np.arange(12.0)
    np.testing.assert_array_equal(export.to_sdk_order(v, go2.JOINT_NAMES), v)  # ours = SDK order
    shuffled = [f"{leg}_{g}" for leg in ("FL", "FR", "RL", "RR") for g in go2.JOINT_GROUPS]
    out = export.to_sdk_order(v, shuffled)
    np.testing.assert_array_equal(out[:3], [3, 4, 5])  # FR values came from positions 3..5
    assert export.SDK_MOTOR_INDEX["RL_calf"] == 11


def test_sim2sim_runs_a_few_steps_and_rejects_bad_input(exported, tmp_path):
    mode, env, params, out, _ = exported
    for sc in ("flat", "rough"):
        r = sim2sim.run(out, sc, seconds=0.2)
        assert r["kp"].shape[1] == 12 and np.isfinite(r["kp"]).all()
    with pytest.raises(ValueError, match="unknown scenario"):
        sim2sim.run(out, "moon", seconds=0.1)
    with pytest.raises(FileNotFoundError, match="deploy.json"):
        export.DeployedPolicy(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "policy.onnx").write_bytes((out / "policy.onnx").read_bytes() + b"x")
    (bad / "deploy.json").write_text((out / "deploy.json").read_text())
    with pytest.raises(ValueError, match="checksum"):
        export.DeployedPolicy(bad)


def test_checkpoint_for_other_mode_is_rejected(exported, get_env):
    mode, env, params, out, _ = exported
    from vs_paper.train import load_policy

    other = get_env("IJS", "eval")
    pol_dir = out.parent / f"pol_{mode}0"
    with pytest.raises(ValueError, match="mode, obs, action"):
        load_policy(pol_dir, env=other)
