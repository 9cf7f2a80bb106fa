"""Each reward term on hand-made states: sign, magnitude and the gates."""
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import go2, rewards as R

P = R.RewardParams()


def inputs(**kw):
    base = dict(
        command=jnp.zeros(3), lin_vel_body=jnp.zeros(3), ang_vel_body=jnp.zeros(3), lin_vel_world=jnp.zeros(3),
        ang_vel_world=jnp.zeros(3), gravity_body=jnp.array([0.0, 0.0, -1.0]), base_height=jnp.float32(0.3),
        joint_pos=jnp.asarray(go2.DEFAULT_JOINT_POS), joint_vel=jnp.zeros(12), last_joint_vel=jnp.zeros(12),
        torque=jnp.zeros(12), action=jnp.zeros(16), last_action=jnp.zeros(16),
        target=jnp.asarray(go2.DEFAULT_JOINT_POS), target_unclipped=jnp.asarray(go2.DEFAULT_JOINT_POS),
        soft_limits=jnp.asarray(go2.SOFT_LIMITS), kp_raw=jnp.full(12, 40.0), kp_range=jnp.array([20.0, 60.0]),
        kp_limit_scale=jnp.float32(1.0 / 40.0),
        default_joint_pos=jnp.asarray(go2.DEFAULT_JOINT_POS),
        foot_pos=jnp.array([[0.2, -0.1, 0.0], [0.2, 0.1, 0.0], [-0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]]),
        foot_floor_dist=jnp.zeros(4),
        foot_vel=jnp.zeros((4, 3)), foot_contact=jnp.ones(4), first_contact=jnp.zeros(4), air_time=jnp.zeros(4),
        com=jnp.array([0.0, 0.0, 0.3]), collision_dist=jnp.full(11, 0.2), terminated=jnp.float32(0.0), dt=0.02,
    )
    base.update({k: jnp.asarray(v, jnp.float32) if k != "dt" else v for k, v in kw.items()})
    return R.RewardInputs(**base)


def f(name, **kw):
    return float(R.REGISTRY[name](inputs(**kw), P))


def test_tracking_terms():
    assert f("tracking_lin_vel", command=[0.5, 0, 0], lin_vel_body=[0.5, 0, 0]) == pytest.approx(1.0)
    assert f("tracking_lin_vel", command=[0.5, 0, 0]) == pytest.approx(np.exp(-4 * 0.25), rel=1e-5)
    assert f("tracking_ang_vel", command=[0, 0, 1.0], ang_vel_body=[0, 0, 0.5]) == pytest.approx(np.exp(-1.0), rel=1e-5)


def test_base_motion_penalties():
    assert f("lin_vel_z", lin_vel_world=[1.0, 2.0, 0.5]) == pytest.approx(0.25)
    assert f("ang_vel_xy", ang_vel_world=[0.3, 0.4, 9.0]) == pytest.approx(0.25)
    assert f("orientation", gravity_body=[0.6, 0.0, -0.8]) == pytest.approx(0.36)
    assert f("orientation") == 0.0
    assert f("base_height", base_height=0.25) == pytest.approx(0.0025)


def test_feet_air_time_rewards_long_steps_only_when_moving():
    kw = dict(air_time=[0.3, 0.05, 0.0, 0.0], first_contact=[1, 1, 0, 0])
    assert f("feet_air_time", command=[0.5, 0, 0], **kw) == pytest.approx((0.3 - 0.1) + (0.05 - 0.1))
    assert f("feet_air_time", command=[0.05, 0, 0], **kw) == 0.0  # |cmd| <= 0.1: gated off


def test_joint_and_power_terms():
    assert f("joint_acc", joint_vel=np.full(12, 0.02)) == pytest.approx(12 * 1.0)
    tau = np.array([1.0, 2, 3] * 4)
    qd = np.array([1.0, -1, 1] * 4)
    assert f("power", torque=tau, joint_vel=qd) == pytest.approx(24.0)
    assert f("power_distribution", torque=tau, joint_vel=qd) == pytest.approx(0.0)  # even legs
    qd2 = np.concatenate([np.ones(3), np.zeros(9)])
    assert f("power_distribution", torque=np.ones(12), joint_vel=qd2) == pytest.approx(np.var([3, 0, 0, 0]))
    tgt = np.asarray(go2.DEFAULT_JOINT_POS) + 0.1
    assert f("joint_tracking", target=tgt) == pytest.approx(12 * 0.01, rel=1e-4)
    assert f("action_rate", action=np.ones(16)) == pytest.approx(16.0)


def test_foot_terms():
    vel = np.zeros((4, 3))
    vel[0, :2] = [0.3, 0.4]
    assert f("foot_slip", foot_vel=vel) == pytest.approx(0.25)
    airborne = np.array([[0.2, -0.1, 0.05]] * 4)
    assert f("foot_slip", foot_vel=vel, foot_pos=airborne, foot_floor_dist=np.full(4, 0.0325),
             foot_contact=np.zeros(4)) == 0.0
    # a low-swinging foot, 8 mm above the floor (its centre 2.55 cm up), slips too
    assert f("foot_slip", foot_vel=vel, foot_floor_dist=np.full(4, 0.008), foot_contact=np.zeros(4)) == pytest.approx(0.25)
    assert f("foot_slip", foot_vel=vel, foot_floor_dist=np.full(4, 0.012), foot_contact=np.zeros(4)) == 0.0
    # clearance: feet on the floor moving at 0.5 m/s are 0.09 m below the target height
    assert f("foot_clearance", foot_vel=vel) == pytest.approx(0.09**2 * 0.5, rel=1e-5)


def test_com_is_squared_distance_to_feet_centroid():
    assert f("com") == pytest.approx(0.0, abs=1e-12)
    assert f("com", com=[0.03, 0.04, 0.3]) == pytest.approx(0.0025)


def test_hip_collision_termination_standstill_limits():
    assert f("hip", command=[0.5, 0, 0]) == pytest.approx(1.0)
    q = np.asarray(go2.DEFAULT_JOINT_POS).copy()
    q[0] += 0.5
    assert f("hip", command=[0.5, 0, 0], joint_pos=q) == pytest.approx(np.exp(-1.0), rel=1e-5)
    assert f("hip", joint_pos=q) == 0.0
    # gate: any |cmd_i| > 0.05 (authors' code), not ‖cmd‖ > 0.1
    assert f("hip", command=[0.06, 0, 0]) == pytest.approx(1.0)
    assert f("hip", command=[0.04, 0.04, 0.04]) == 0.0
    dist = np.full(11, 0.2)
    dist[[0, 5]] = [0.04, -0.01]
    assert f("collision", collision_dist=dist) == 2.0
    assert f("termination", terminated=1.0) == 1.0
    assert f("stand_still", joint_pos=q) == pytest.approx(0.5)
    assert f("stand_still", joint_pos=q, command=[0.3, 0, 0]) == 0.0
    tu = np.asarray(go2.DEFAULT_JOINT_POS).copy()
    tu[2] = go2.SOFT_LIMITS[2, 1] + 0.2
    kp = np.full(12, 40.0)
    kp[0] = 68.0  # Kp/p_gain 1.7: 0.2 above the range in units of p_gain
    assert f("limits", target_unclipped=tu, kp_raw=kp) == pytest.approx(0.2 + 0.2, rel=1e-4)


def _authors_stiff_limits(kp, p_gain):
    """The authors' Kp part of rew_limits, written out: Σ_j violation of Kp_j outside [0.5, 1.5]·p_gain [N·m/rad]."""
    lo, hi = 0.5 * p_gain, 1.5 * p_gain
    return sum(max(lo - k, 0.0) + max(k - hi, 0.0) for k in kp)


def test_limits_kp_part_at_the_authors_scale():
    """A hand-built Kp vector (below, inside and above [20, 60], and negative): the "nm_per_rad" scale is the
    authors' formula, the "p_gain" scale that divided by p_gain (1/40 of it), and the env's scale factor
    follows PolicySettings.kp_limit_units."""
    kp = np.array([10.0, 20.0, 65.0, 40.0, -5.0, 60.0, 59.0, 19.5, 100.0, 40.0, 40.0, 40.0])
    authors = _authors_stiff_limits(kp, 40.0)
    assert authors == pytest.approx(10 + 5 + 25 + 0.5 + 40)
    def at(scale):
        return f("limits", kp_raw=kp, kp_limit_scale=scale)
    assert at(1.0) == pytest.approx(authors, rel=1e-6)
    assert at(1.0 / 40.0) == pytest.approx(authors / 40.0, rel=1e-6)
    from vs_paper.env import make_env
    from vs_paper.policy_settings import PolicySettings

    env = make_env("PLS")  # p_gain 40
    assert float(env.task_for(PolicySettings("PLS", kp_limit_units="nm_per_rad")).kp_limit_scale) == 1.0
    assert float(env.task.kp_limit_scale) == pytest.approx(1.0 / 40.0)
    with pytest.raises(ValueError, match="kp_limit_units"):
        PolicySettings("PLS", kp_limit_units="N/m")


def test_weights_validated_and_total_clipped():
    R.check_weights(R.DEFAULT_WEIGHTS)
    with pytest.raises(ValueError, match="unknown terms \\['foo'\\]"):
        R.check_weights({**R.DEFAULT_WEIGHTS, "foo": 1.0})
    w = dict(R.DEFAULT_WEIGHTS)
    del w["com"]
    with pytest.raises(ValueError, match="without a weight \\['com'\\]"):
        R.check_weights(w)
    x = inputs(command=[0.5, 0, 0], lin_vel_body=[0.5, 0, 0], lin_vel_world=[0.5, 0, 0])
    terms = R.weighted_terms(x, R.DEFAULT_WEIGHTS, P)
    assert terms["tracking_lin_vel"] == pytest.approx(1.5 * 0.02)
    assert float(R.total_reward(terms)) == pytest.approx(sum(float(v) for v in terms.values()), rel=1e-5)
    bad = {"termination": jnp.float32(-0.2), "tracking_lin_vel": jnp.float32(0.03)}
    assert float(R.total_reward(bad)) == 0.0
    assert float(R.total_reward(bad, floor=False)) == pytest.approx(-0.17)
    assert "com" not in R.weighted_terms(x, {**R.DEFAULT_WEIGHTS, "com": 0.0}, P)
