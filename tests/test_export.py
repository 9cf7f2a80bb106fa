"""Export: ONNX parity with the JAX policy, deploy.json round trip and contents, SDK joint order, sim2sim steps."""
import ast
import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from vs_paper import deploy, export, go2, ppo, randomization, sim2sim, stiffness
from vs_paper.env import EnvConfig
from vs_paper.observation import ACTOR
from vs_paper.checkpoint import config_to_dict, save_checkpoint, write_json
from vs_paper.config import TrainConfig

COMMITTED_PLS = Path(__file__).resolve().parent.parent / "data" / "policies" / "PLS" / "seed0"


@pytest.fixture(scope="module", params=["PLS", "HJLS", "P20"])
def exported(request, tmp_path_factory, get_env):
    mode = request.param
    env = get_env(mode, "eval")
    params = ppo.init_params(jax.random.PRNGKey(3), env.obs_size, env.privileged_size, env.action_size,
                             actor_out_scale=1.0)  # non-trivial outputs
    pol_dir = tmp_path_factory.mktemp(f"pol_{mode}")
    write_json(pol_dir / "env_config.json", config_to_dict(env.config))
    write_json(pol_dir / "train_config.json", config_to_dict(TrainConfig()))
    import optax

    save_checkpoint(pol_dir, 1, params, optax.adam(1e-3).init(params), jnp.float32(1e-3), jax.random.PRNGKey(0),
                    TrainConfig(), mode, env)
    out = tmp_path_factory.mktemp(f"exp_{mode}")
    cfg = export.export_policy(pol_dir, out)
    return mode, env, params, out, cfg, pol_dir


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
    mode, env, params, out, *_ = exported
    pol = deploy.DeployedPolicy(out)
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
    mode, env, params, out, cfg, _ = exported
    pol = deploy.DeployedPolicy(out)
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
    mode, env, params, out, *_ = exported
    pol = deploy.DeployedPolicy(out)
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    s = jax.jit(env.step)(s, jnp.asarray(np.linspace(-0.5, 0.5, env.action_size), jnp.float32))
    d = s.pipeline_state
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(d.qpos[3:7], np.float64))  # the current orientation, as an IMU reads it
    rot = rot.reshape(3, 3)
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
    mode, env, params, out, *_ = exported
    for sc in ("flat", "rough"):
        r = sim2sim.run(out, sc, seconds=0.2)
        assert r["kp"].shape[1] == 12 and np.isfinite(r["kp"]).all()
    with pytest.raises(ValueError, match="unknown scenario"):
        sim2sim.run(out, "moon", seconds=0.1)
    with pytest.raises(FileNotFoundError, match="deploy.json"):
        deploy.DeployedPolicy(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "policy.onnx").write_bytes((out / "policy.onnx").read_bytes() + b"x")
    (bad / "deploy.json").write_text((out / "deploy.json").read_text())
    with pytest.raises(ValueError, match="checksum"):
        deploy.DeployedPolicy(bad)


def test_checkpoint_for_other_mode_is_rejected(exported, get_env):
    mode, env, params, out, cfg, pol_dir = exported
    from vs_paper.checkpoint import load_policy

    other = get_env("IJS", "eval")
    with pytest.raises(ValueError, match="mode, obs, action"):
        load_policy(pol_dir, env=other)


def test_export_source_has_no_duplicate_dict_keys():
    """A repeated key in a dict literal silently drops the first value (deploy.json lost its stiffness slice)."""
    tree = ast.parse(Path(export.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            keys = [k.value for k in node.keys if isinstance(k, ast.Constant)]
            dup = {k for k in keys if keys.count(k) > 1}
            assert not dup, f"export.py line {node.lineno}: dict literal repeats keys {dup}"


def test_action_slices_are_in_deploy_json(exported):
    mode, env, params, out, cfg, _ = exported
    a = json.loads((out / "deploy.json").read_text())["action"]
    assert a["target_slice"] == [0, 12] and a["stiffness_slice"] == [12, env.action_size]
    assert isinstance(a["stiffness"], dict) and a["stiffness"]["kind"] == stiffness.get_mode(mode).kind


def test_deploy_json_records_training_setup_from_config():
    # unusual values, so that a hard-coded copy of the defaults would fail
    dr = dataclasses.replace(randomization.DomainRandConfig(), delay_substeps_max=2, noise_joint_vel=0.7,
                             noise_gravity=0.03)
    if hasattr(dr, "delay_substeps_min"):
        dr = dataclasses.replace(dr, delay_substeps_min=1)
    lo = getattr(dr, "delay_substeps_min", 0)
    env_cfg = EnvConfig(domain_rand=dr, command_range=((-0.8, 1.2), (-0.5, 0.5), (-1.5, 1.5)), contacts="all")
    mode = stiffness.get_mode("HJLS")
    cfg = export.deploy_config("HJLS", 33 + mode.action_size + 3, env_cfg)
    m = cfg["model"]
    assert m["file"] == "assets/go2.xml" and m["training_contacts"] == "all"
    assert m["sha256"] == hashlib.sha256(go2.MODEL_XML.read_bytes()).hexdigest()
    assert [j["joint"] for j in m["joint_motors"]] == [f"{n}_joint" for n in go2.JOINT_NAMES]
    assert [j["qpos_index"] for j in m["joint_motors"]] == list(range(7, 19))
    assert [a["actuator"] for a in m["sim_only_actuators"]] == ["f_x", "f_y"]
    assert len(m["training_colliding_geoms"]) > 4
    assert export.deploy_config("PLS", 52)["model"]["training_colliding_geoms"] == list(go2.FOOT_GEOMS)
    np.testing.assert_allclose(cfg["start"]["sim_qpos"], go2.DEFAULT_QPOS)
    su = cfg["start"]["standup"]
    assert su["duration_s"] > 0 and 0 < su["kp"] <= max(mode.kp_range) and su["kd"] > 0
    delay = cfg["training_randomization"]["action_delay"]
    assert delay["substeps"] == [lo, 2] and delay["seconds"] == pytest.approx([lo * go2.PHYSICS_DT, 2 * go2.PHYSICS_DT])
    noise = {b["name"]: b["train_noise"] for b in cfg["observation"]["layout"]}
    assert noise == {"base_lin_vel": dr.noise_lin_vel, "base_ang_vel": dr.noise_ang_vel, "projected_gravity": 0.03,
                     "joint_pos_minus_default": dr.noise_joint_pos, "joint_vel": 0.7, "last_action": 0.0,
                     "command": 0.0}
    assert cfg["command_limits"] == {"vx": [-0.8, 1.2], "vy": [-0.5, 0.5], "yaw_rate": [-1.5, 1.5]}
    assert cfg["action"]["stiffness"]["kd_factor"] == stiffness.KD_FACTOR
    assert cfg["torque_limits"] == go2.TORQUE_LIMITS.tolist()
    assert cfg["control_dt"] == go2.CTRL_DT and cfg["physics_substeps"] == go2.N_SUBSTEPS
    scales = {b["name"]: b["scale"] for b in cfg["observation"]["layout"]}
    assert scales == {b.name: b.scale for b in ACTOR} and scales["joint_vel"] == 0.1
    off = export.deploy_config("PLS", 52, EnvConfig(domain_rand=randomization.off()))
    assert off["training_randomization"]["action_delay"]["substeps"] == [0, 0]
    assert all(b["train_noise"] == 0.0 for b in off["observation"]["layout"])
    assert not off["hardware_ready"]
    assert any("domain randomization" in r for r in off["hardware_not_ready_because"])


def test_blind_export_is_hardware_ready_and_non_blind_says_why(tmp_path):
    assert (COMMITTED_PLS / "params.npz").is_file(), f"committed policy {COMMITTED_PLS} missing"
    sighted = export.export_policy(COMMITTED_PLS, tmp_path / "PLS")
    assert sighted["hardware_ready"] is False
    assert any("linear velocity" in r and "blind" in r for r in sighted["hardware_not_ready_because"])
    # the committed blind policy, with its passing walking check of these params (test_hardware_ready.py: the
    # check must be of these very files; the sighted PLS weights declared blind fail it)
    pol = tmp_path / "PLS_blind_policy"
    shutil.copytree(COMMITTED_PLS.parent.parent / "PLS_blind" / "seed0", pol)
    blind = export.export_policy(pol, tmp_path / "PLS_blind", walking_check="require")
    on_disk = json.loads((tmp_path / "PLS_blind" / "deploy.json").read_text())
    assert on_disk["hardware_ready"] is True and on_disk["hardware_not_ready_because"] == []
    assert on_disk["observation"]["blind"] is True
    assert on_disk["observation"]["layout"][0]["name"] == "base_lin_vel"
    assert on_disk["observation"]["layout"][0]["train_noise"] == 0.0
    assert blind == on_disk
    # ... but not when it fails the walking check
    chk = json.loads((pol / "walking_check.json").read_text())
    (pol / "walking_check.json").write_text(json.dumps({**chk, "passes": False, "vel_error": 0.19}))
    failing = export.export_policy(pol, tmp_path / "PLS_blind_failing", walking_check="require")
    assert failing["hardware_ready"] is False
    assert any("walking check" in r and "0.190 m/s > 0.05" in r for r in failing["hardware_not_ready_because"])
    # both robot-side loops zero the block
    pol_rt = deploy.DeployedPolicy(tmp_path / "PLS_blind")
    parts = {"base_lin_vel": [1.0, 2.0, 3.0], "base_ang_vel": [0.1, 0.2, 0.3], "projected_gravity": [0, 0, -1.0],
             "joint_pos_minus_default": np.zeros(12), "joint_vel": np.ones(12), "command": [0.5, 0, 0]}
    assert np.all(pol_rt.build_obs(parts)[:3] == 0.0)
