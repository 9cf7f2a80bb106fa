import mujoco
import numpy as np
import pytest

from vs_paper import control, go2


def test_model_masses_joint_order_and_pose():
    m = go2.load_model(contacts="all")
    mass = {m.body(i).name: m.body_mass[i] for i in range(m.nbody)}
    assert mass["trunk"] == pytest.approx(6.921)
    for leg in go2.LEGS:
        assert mass[f"{leg}_hip"] == pytest.approx(0.678)
        assert mass[f"{leg}_thigh"] == pytest.approx(1.152)
        assert mass[f"{leg}_calf"] == pytest.approx(0.241352)
        assert mass[f"{leg}_foot"] == pytest.approx(0.0545)
    assert m.body_mass.sum() == pytest.approx(15.4243, abs=2e-4)  # docs/model.md §2.6
    assert go2.TOTAL_MASS == pytest.approx(m.body_mass.sum(), abs=1e-5)
    # body indices of docs/model.md §2.6: 1 trunk, 2 FR_hip .. 5 FR_foot, 6 FL_hip, 10 RR_hip, 14 RL_hip
    assert [m.body(i).name for i in (1, 2, 5, 6, 10, 14)] == ["trunk", "FR_hip", "FR_foot", "FL_hip", "RR_hip", "RL_hip"]
    joints = [m.joint(m.jnt_qposadr.tolist().index(7 + j)).name for j in range(12)]
    assert joints == [f"{n}_joint" for n in go2.JOINT_NAMES]
    assert [m.actuator(i).name for i in range(m.nu)] == list(go2.JOINT_NAMES) + ["f_x", "f_y"]
    np.testing.assert_allclose(m.key_qpos[0], go2.DEFAULT_QPOS, atol=1e-7)
    np.testing.assert_allclose(go2.DEFAULT_JOINT_POS[[0, 3, 6, 9]], [-0.1, 0.1, -0.1, 0.1])
    assert m.opt.timestep == pytest.approx(0.005)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.impratio == pytest.approx(100)
    np.testing.assert_allclose(m.dof_armature, 0.01)
    np.testing.assert_allclose(m.dof_damping, 0.0)
    assert not m.jnt_limited.any()


def test_soft_limits_match_spec():
    np.testing.assert_allclose(go2.SOFT_LIMITS[0], [-0.94248, 0.94248], atol=1e-5)
    np.testing.assert_allclose(go2.SOFT_LIMITS[1], [-1.31772, 3.23762], atol=1e-5)
    np.testing.assert_allclose(go2.SOFT_LIMITS[7], [-0.27053, 4.28482], atol=1e-5)
    np.testing.assert_allclose(go2.SOFT_LIMITS[2], [-2.62845, -0.93201], atol=1e-5)
    np.testing.assert_allclose(go2.TORQUE_LIMITS[:3], [23.7, 23.7, 35.55])


def test_collision_geometry():
    m = go2.load_model(contacts="all")
    robot = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and m.geom_group[g] == 3]
    assert len(robot) == 23 and all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE for g in robot)
    assert m.geom("FR").size[0] == pytest.approx(0.0175)
    assert m.geom("base_0").size[0] == pytest.approx(0.057)
    np.testing.assert_allclose(m.geom("FR").friction, [0.8, 0.02, 0.01])
    feet_only = go2.load_model(contacts="feet")
    colliding = [m.geom(g).name for g in range(m.ngeom)
                 if (feet_only.geom_contype[g] or feet_only.geom_conaffinity[g]) and m.geom_bodyid[g] != 0]
    assert sorted(colliding) == sorted(go2.FOOT_GEOMS)


def _stand(m, kp, kd, seconds=2.0):
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for _ in range(int(seconds / m.opt.timestep)):
        tau = np.clip(kp * (go2.DEFAULT_JOINT_POS - d.qpos[7:]) - kd * d.qvel[6:], -go2.TORQUE_LIMITS, go2.TORQUE_LIMITS)
        d.ctrl[:12] = tau
        mujoco.mj_step(m, d)
    return d


def test_settled_standing_height():
    d = _stand(go2.load_model(contacts="all"), 40.0, 0.2 * np.sqrt(40.0))
    assert d.qpos[2] == pytest.approx(0.275, abs=0.006)  # docs/model.md §2.8: ≈ 0.275 m with Kp 40
    assert d.xmat[1].reshape(3, 3)[2, 2] > 0.99


def test_bad_inputs():
    with pytest.raises(ValueError, match="valid choices"):
        go2.load_model(contacts="none")
    with pytest.raises(FileNotFoundError, match="assets"):
        go2.load_model(xml_path="/nonexistent/go2.xml")


def test_joint_targets_scale_and_clip():
    a = np.zeros(16, np.float32)
    a[0], a[1] = 1.0, 1.0
    q = np.asarray(control.joint_targets(a))
    assert q[0] == pytest.approx(-0.1 + 0.5 * 0.6)  # hip scale 0.6
    assert q[1] == pytest.approx(0.8 + 0.5)
    a[2] = 10.0  # far past the calf soft limit
    assert np.asarray(control.joint_targets(a))[2] == pytest.approx(go2.SOFT_LIMITS[2, 1])
    assert np.asarray(control.joint_targets(a, clip=False))[2] == pytest.approx(-1.5 + 5.0)
