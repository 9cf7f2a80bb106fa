"""vs_paper.robot_sim's MuJoCo Go2 (no DDS): motor slots, the motor drivers' PD, and vs_paper.robot's loop
driving it in lockstep through the same LowState_/LowCmd_ numbers. The lockstep walk is also the cheap
negative check: with two legs' motor slots swapped the same policy does not walk.
"""
from pathlib import Path

import numpy as np
import pytest

from vs_paper import deploy, go2, go2_dds, go2_link, robot, robot_sim

ROOT = Path(__file__).resolve().parent.parent
BLIND = ROOT / "data" / "export" / "PLS_blind"
S, C = robot_sim.SimGo2.STATE, robot_sim.SimGo2.CMD


def motor_q(flat) -> np.ndarray:
    return np.array([flat[S.index[("motor_state", i, "q")]] for i in range(12)])


def low_cmd(q, kp, kd, mode=1) -> list:
    flat = C.flatten(go2_dds.zero(go2_dds.LowCmd_))
    for i in range(12):
        for f, v in (("mode", mode), ("q", q[i]), ("kp", kp[i]), ("kd", kd[i])):
            flat[C.index[("motor_cmd", i, f)]] = v
    flat[C.crc_index] = C.crc(flat)
    return flat


def test_motor_slot_i_carries_joint_motor_order_i():
    sim = robot_sim.SimGo2("standing")
    for i, name in enumerate(go2_dds.MOTOR_ORDER):
        sim.d.qpos[sim.m.joint(f"{name}_joint").qposadr[0]] = 0.01 * (i + 1)
    st = sim.low_state(tick=42)
    np.testing.assert_allclose(motor_q(st), 0.01 * np.arange(1, 13), rtol=1e-6)
    assert st[S.index[("tick",)]] == 42 and st[S.crc_index] == S.crc(st)
    msg = S.build(st)
    assert go2_dds.crc_ok(msg) and np.isclose(np.linalg.norm(msg.imu_state.quaternion), 1.0)


def test_the_pd_law_runs_only_for_motors_in_servo_mode():
    sim = robot_sim.SimGo2("standing")
    target = np.asarray(go2.DEFAULT_JOINT_POS, float) + 0.3
    sim.apply(low_cmd(target, np.full(12, 40.0), np.full(12, 1.0), mode=1))
    q0 = sim.d.qpos[sim.qpos_i].copy()
    sim.step()
    tau = sim.d.ctrl[sim.act_i]
    want = np.clip(40.0 * (target - q0) - 1.0 * 0.0, -sim.tau_max, sim.tau_max)
    np.testing.assert_allclose(tau, want, rtol=1e-9)
    sim.apply(low_cmd(target, np.full(12, 40.0), np.full(12, 1.0), mode=0))
    sim.step()
    assert np.all(sim.d.ctrl == 0.0)  # motors off: no torque, not even damping


def test_the_joints_stop_at_the_go2s_hard_limits():
    sim = robot_sim.SimGo2("lying")
    q = sim.d.qpos[sim.qpos_i]
    assert np.all(q >= go2.HARD_LIMITS[:, 0] - 0.02) and np.all(q <= go2.HARD_LIMITS[:, 1] + 0.02)
    assert sim.d.qpos[2] < 0.12  # lying on the floor


class Lockstep:
    """A SimGo2 driven by the controller's simulated clock: before each read the physics catches up with
    the clock; state and commands go through the controller's own message code (go2_link.Go2Messages)
    and robot_sim's checks of a LowCmd (lowcmd_fault), as over DDS. ``swap``: slots whose joints are
    exchanged in the simulator (a wrong motor order)."""

    def __init__(self, clock, cfg, sticks=(0.0, 0.5, 0.0), swap=()):
        self.sim, self.clock, self.sticks = robot_sim.SimGo2("lying"), clock, sticks
        self.t0 = clock.t
        for a, b in swap:
            for arr in (self.sim.qpos_i, self.sim.qvel_i, self.sim.act_i):
                arr[[a, b]] = arr[[b, a]]
        self.msg = go2_link.Go2Messages(cfg)
        self.sim.remote = go2_dds.pack_remote(sticks[0], sticks[1], sticks[2], 0.0)

    def read(self):
        while self.t0 + self.sim.t + self.sim.dt <= self.clock.t:
            self.sim.step()
        self.state = self.msg.state(self.sim.low_state(int(self.sim.t * 1e3)))
        return self.state

    def send(self, q, kp, kd):
        flat = self.msg.command(q, kp, kd)
        assert robot_sim.lowcmd_fault(flat) is None, robot_sim.lowcmd_fault(flat)
        self.sim.apply(flat)

    def remote(self):
        return self.state["remote"]

    def other_writers(self):
        return []


class Clock:
    def __init__(self):
        self.t = 0.0

    def sleep(self, dt):
        self.t += max(dt, 1e-4)


@pytest.fixture(scope="module")
def policy():
    return deploy.DeployedPolicy(BLIND, threads=1)


def walk(policy, swap=(), seconds=3.0):
    clock = Clock()
    link = Lockstep(clock, policy.cfg, swap=swap)
    policy.reset()
    ctl = robot.Controller(policy, link, clock=lambda: clock.t, sleep=clock.sleep, say=lambda m: None)
    rc = ctl.run(seconds=seconds)
    return rc, ctl, link.sim


def test_the_controller_stands_the_sim_up_and_walks_it(policy):
    rc, ctl, sim = walk(policy)
    assert rc == 0, ctl.damped_because
    n_up = int(round((policy.cfg["start"]["standup"]["duration_s"] + policy.cfg["start"]["standup"]["hold_s"]) / 0.02))
    assert ctl.log["phase"][n_up] == 1
    dx = sim.d.qpos[0]
    assert dx > 0.5 * 0.5 * 3.0, f"only {dx:.2f} m in 3 s at 0.5 m/s"
    assert sim.d.qpos[2] > 0.2 and not deploy.fallen(sim.d.qpos[3:7])


def test_with_two_legs_motor_slots_swapped_it_does_not_walk(policy):
    """The negative check: FR and FL exchanged in the robot (slots 0-2 <-> 3-5). The stand-up alone may
    pass (the legs' targets differ by a hip sign), the walk must not."""
    rc, ctl, sim = walk(policy, swap=((0, 3), (1, 4), (2, 5)))
    walked = rc == 0 and sim.d.qpos[0] > 0.5 * 0.5 * 3.0 and sim.d.qpos[2] > 0.2
    assert not walked, (rc, ctl.damped_because, sim.d.qpos[:3])


def test_the_controllers_lowcmd_is_filled_as_unitrees_examples_and_the_sim_checks_it():
    """Unitree's Go2 examples (unitree_sdk2 go2_stand_example.cpp InitLowCmd): head 0xFE 0xEF, level_flag
    0xFF, all 20 slots mode 1, the 8 without a motor at PosStopF / VelStopF with no gain or torque. The
    sim drops a frame whose header or unused slots differ, as well as one whose CRC is wrong."""
    cfg = deploy.read_deploy_json(BLIND)
    flat = list(go2_link.Go2Messages(cfg).command(np.full(12, 0.3), np.full(12, 25.0), np.full(12, 0.8)))
    msg = C.build(flat)
    assert list(msg.head) == [0xFE, 0xEF] and msg.level_flag == 0xFF and go2_dds.crc_ok(msg)
    assert all(m.mode == 1 for m in msg.motor_cmd)
    for m in msg.motor_cmd[:12]:
        assert (m.q, m.dq, m.kp, m.kd, m.tau) == (np.float32(0.3), 0.0, 25.0, np.float32(0.8), 0.0)
    for m in msg.motor_cmd[12:]:
        assert (m.q, m.dq, m.kp, m.kd, m.tau) == (go2_dds.POS_STOP_F, go2_dds.VEL_STOP_F, 0.0, 0.0, 0.0)
    assert robot_sim.lowcmd_fault(flat) is None

    def changed(path, value):
        f = list(flat)
        f[C.index[path]] = value
        f[C.crc_index] = C.crc(f)  # a right CRC over a wrong header: the header check must catch it
        return f

    assert robot_sim.lowcmd_fault(changed(("head", 0), 0)) == "header"
    assert robot_sim.lowcmd_fault(changed(("head", 1), 0xFE)) == "header"
    assert robot_sim.lowcmd_fault(changed(("level_flag",), 0)) == "header"  # what the SDK binding sends
    assert robot_sim.lowcmd_fault(changed(("motor_cmd", 15, "kp"), 5.0)) == "unused slot"
    assert robot_sim.lowcmd_fault(changed(("motor_cmd", 19, "tau"), 1.0)) == "unused slot"
    assert robot_sim.lowcmd_fault(changed(("motor_cmd", 12, "q"), 0.0)) is None  # unitree_mujoco's fill: q = 0
    bad_crc = list(flat)
    bad_crc[C.crc_index] ^= 1
    assert robot_sim.lowcmd_fault(bad_crc) == "crc"


def test_the_remote_travels_in_lowstate_as_unitrees_layout():
    sim = robot_sim.SimGo2("standing")
    sim.remote = go2_dds.pack_remote(0.25, -0.5, 0.75, 0.0, 1 << go2_dds.REMOTE_KEY_BITS["B"])
    st = go2_link.Go2Messages(deploy.read_deploy_json(BLIND)).state(sim.low_state(tick=1))
    assert st["remote"] == (0.25, -0.5, 0.75, 0.0, 1 << 9)
