"""vs_paper.robot's control loop and safety rules, on a stand-in robot and a simulated clock (no DDS).

A MuJoCo robot on DDS is tests/test_robot_dds.py; here every rule of the module docstring is checked
deterministically: refusal (a deploy.json field it cannot use, an export not hardware-ready, another
writer of rt/lowcmd), stand-up then policy from the sticks, damping on a non-finite action, a silent
robot, a joint out of its limits, the e-stop button, a second writer appearing, Ctrl-C, a dry run that
sends nothing, and the motor-order mapping.
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vs_paper import deploy, go2_link, robot

ROOT = Path(__file__).resolve().parent.parent
BLIND = ROOT / "data" / "export" / "PLS_blind"  # hardware-ready
PLS = ROOT / "data" / "export" / "PLS"  # not: needs the base velocity


class Clock:
    """Simulated seconds: ``sleep`` advances them (and may raise ``at`` a given time, for Ctrl-C)."""

    def __init__(self):
        self.t = 100.0
        self.interrupt_at = None
        self.jump = {}  # {time: seconds}: the machine stalls for that long once the time is reached
        self.stalled = []  # (start, end) of past stalls

    def now(self):
        return self.t

    def sleep(self, dt):
        before = self.t
        self.t += max(dt, 1e-4)
        for at, extra in list(self.jump.items()):
            if self.t >= at:
                self.stalled.append((before, self.t + extra))
                self.t += extra
                del self.jump[at]
        if self.interrupt_at is not None and self.t >= self.interrupt_at:
            self.interrupt_at = None
            raise KeyboardInterrupt


class FakeGo2:
    """What go2_link.Go2Link gives, from a robot standing at ``q0`` whose readings change every 5 ms (IMU noise),
    until ``silent_at`` [s]; ``faults``: {time: function(state) -> None} applied from that time on."""

    def __init__(self, clock, q0, sticks=(0.0, 0.0, 0.0), keys_at=None, silent_at=None, lin_vel=False):
        self.clock, self.q0 = clock, np.asarray(q0, float)
        self.sticks, self.keys_at, self.silent_at = sticks, keys_at, silent_at
        self.faults, self.lin_vel = {}, lin_vel
        self.writers = {}  # {time: description}: another writer of rt/lowcmd announced from that time on
        self.sent = []  # (time, q, kp, kd)

    def read(self):
        t = self.clock.now() if self.silent_at is None else min(self.clock.now(), self.silent_at)
        for a, b in self.clock.stalled:  # the robot stalled with the machine: its next reading comes 5 ms later
            if a <= t < b + 0.005:
                t = a
        k = int(t / 0.005)
        rng = np.random.default_rng(k)
        s = {"q": self.q0.copy(), "dq": np.zeros(12), "quat": np.array([1.0, 0, 0, 0]),
             "gyro": rng.normal(0, 0.005, 3), "acc": np.array([0, 0, 9.81]), "tau": np.zeros(12), "tick": 0}
        if self.lin_vel:
            s["lin_vel"] = np.zeros(3)
        for at, f in self.faults.items():
            if t >= at:
                f(s)
        return s

    def send(self, q, kp, kd):
        self.sent.append((self.clock.now(), np.array(q), np.array(kp), np.array(kd)))

    def remote(self):
        keys = 0 if self.keys_at is None or self.clock.now() < self.keys_at else 1 << robot.KEY_BITS["B"]
        return (*self.sticks[:2], self.sticks[2], 0.0, keys)

    def other_writers(self):
        return [w for at, w in self.writers.items() if self.clock.now() >= at]


@pytest.fixture(scope="module")
def policy():
    return deploy.DeployedPolicy(BLIND, threads=1)


def controller(policy, **kw):
    clock = Clock()
    policy.reset()
    link = FakeGo2(clock, policy.cfg["default_joint_pos"], **kw)
    said = []
    return robot.Controller(policy, link, clock=clock.now, sleep=clock.sleep, say=said.append), link, clock, said


def standup_s(cfg):
    su = cfg["start"]["standup"]
    return su["duration_s"] + su["hold_s"]


def assert_damping(cfg, sent):
    kp, kd = deploy.damping(cfg)
    np.testing.assert_array_equal(sent[2], kp)
    np.testing.assert_array_equal(sent[3], kd)
    assert kd[0] == cfg["start"]["standup"]["kd"] > 0


def test_refuses_an_export_that_is_not_hardware_ready_unless_sim(capsys, monkeypatch):
    cfg = json.loads((PLS / "deploy.json").read_text())
    assert cfg["hardware_ready"] is False
    made = []
    monkeypatch.setattr(robot, "Go2Link", lambda *a, **k: made.append(a) or pytest.fail("reached the robot"))
    assert robot.main([str(PLS), "--net", "lo"]) == 2
    err = capsys.readouterr().err
    assert "refused" in err and "not hardware_ready" in err and "base linear velocity" in err and not made

    # --sim: allowed (against robot_sim); a dry run on a stand-in that has odometry, with no LowCmd writer
    clock = Clock()
    links = []
    monkeypatch.setattr(robot, "Go2Link", lambda net, c, odometry, write: links.append(write) or FakeGo2(
        clock, c["default_joint_pos"], lin_vel=odometry))
    assert robot.main([str(PLS), "--net", "lo", "--sim", "--dry-run"]) == 0
    assert "dry run" in capsys.readouterr().out and links == [False]


def test_a_non_blind_policy_without_odometry_does_not_start(monkeypatch):
    pol = deploy.DeployedPolicy(PLS, threads=1)
    clock = Clock()
    link = FakeGo2(clock, pol.cfg["default_joint_pos"], lin_vel=False)
    ctl = robot.Controller(pol, link, clock=clock.now, sleep=clock.sleep, say=lambda m: None)
    assert ctl.run(1.0) == 3 and "odometry" in ctl.damped_because


def test_standup_from_the_current_pose_then_the_policy_from_the_sticks(policy):
    ctl, link, clock, said = controller(policy, sticks=(0.0, 0.5, 0.0))
    q0 = link.q0 + np.linspace(-0.2, 0.2, 12)  # not at the default pose
    link.q0 = q0
    cfg = policy.cfg
    assert ctl.run(seconds=0.1) == 0 and ctl.damped_because == "end of --seconds"
    log = {k: np.array(v) for k, v in ctl.log.items()}
    n_up = int(round(standup_s(cfg) / cfg["control_dt"]))
    assert (log["phase"] == 0).sum() == n_up and (log["phase"] == 1).sum() == 5
    want0 = q0 + (np.asarray(cfg["default_joint_pos"]) - q0) / round(cfg["start"]["standup"]["duration_s"] / 0.02)
    np.testing.assert_allclose(log["q_des"][0], want0, atol=1e-12)
    np.testing.assert_allclose(log["q_des"][n_up - 1], cfg["default_joint_pos"], atol=1e-12)
    assert np.all(log["kp"][:n_up] == cfg["start"]["standup"]["kp"])
    np.testing.assert_allclose(log["command"][n_up:], [[0.5, 0.0, 0.0]] * 5)  # ly 0.5 -> vx 0.5 m/s
    assert np.all(log["kp"][n_up:] != cfg["start"]["standup"]["kp"])  # the policy's own gains
    ticks = np.diff(log["t"])
    np.testing.assert_allclose(ticks, 0.02, atol=1e-9)  # 50 Hz
    assert any("policy has the robot" in m for m in said)
    assert_damping(cfg, link.sent[-1])


def test_damps_on_a_non_finite_action(policy, monkeypatch):
    ctl, link, clock, said = controller(policy)
    t0 = clock.t
    real = policy.act
    monkeypatch.setattr(policy, "act", lambda obs: real(obs) * np.float32(np.nan))
    assert ctl.run(seconds=2.0) == 3
    assert ctl.damped_because.startswith("policy: non-finite")
    assert t0 + robot.DISCOVERY_S <= ctl.log["t"][0]  # the stand-up starts once discovery has had its time
    assert abs(ctl.damped_at - (ctl.log["t"][0] + standup_s(policy.cfg))) < 0.03  # at the first policy tick
    assert_damping(policy.cfg, link.sent[-1])
    assert all(np.isfinite(s[2]).all() for s in link.sent)  # no NaN gain was ever sent


def test_damps_within_50_ms_when_the_robot_goes_silent(policy):
    ctl, link, clock, said = controller(policy)
    link.silent_at = clock.t + 3.5  # during the policy
    assert ctl.run(seconds=5.0) == 3 and ctl.damped_because.startswith("no new LowState for")
    assert 0.050 <= ctl.damped_at - link.silent_at <= 0.050 + 0.005 + 2 * robot.POLL_S
    assert_damping(policy.cfg, link.sent[-1])


def test_a_stall_of_this_process_is_not_taken_for_a_silent_robot(policy):
    """The machine freezes for 100 ms, the controller and the robot with it (robot_sim and vs_paper.robot
    on one core): no damping, the ticks go on after it; a silent robot is still caught after a stall."""
    ctl, link, clock, said = controller(policy)
    clock.jump[clock.t + 3.3] = 0.100
    assert ctl.run(seconds=1.0) == 0 and ctl.stalls == 1
    ctl, link, clock, said = controller(policy)
    clock.jump[clock.t + 3.3] = 0.100
    link.silent_at = clock.t + 3.3
    assert ctl.run(seconds=1.0) == 3 and ctl.damped_because.startswith("no new LowState")


def test_damps_on_a_joint_outside_its_limits(policy):
    ctl, link, clock, said = controller(policy)
    hi = policy.cfg["hard_joint_limits"][4][1]  # FL_thigh
    link.faults[clock.t + 3.5] = lambda s: s["q"].__setitem__(4, hi + robot.LIMIT_MARGIN + 0.01)
    assert ctl.run(seconds=2.0) == 3
    assert "joint FL_thigh" in ctl.damped_because and "outside its limits" in ctl.damped_because
    assert_damping(policy.cfg, link.sent[-1])
    # within the margin: fine (an encoder at a mechanical stop reads a little past it)
    ctl, link, clock, said = controller(policy)
    link.faults[clock.t + 3.5] = lambda s: s["q"].__setitem__(4, hi + robot.LIMIT_MARGIN - 0.01)
    assert ctl.run(seconds=1.0) == 0


def test_damps_on_a_non_finite_reading(policy):
    ctl, link, clock, said = controller(policy)
    link.faults[clock.t + 1.0] = lambda s: s["gyro"].__setitem__(1, np.nan)
    assert ctl.run(seconds=2.0) == 3 and "non-finite gyro" in ctl.damped_because


def test_the_e_stop_button_damps(policy):
    assert robot.E_STOP == "B" and robot.KEY_BITS["B"] == 9
    ctl, link, clock, said = controller(policy)
    link.keys_at = clock.t + 4.0
    assert ctl.run(seconds=5.0) == 3 and ctl.damped_because == "the remote's B button"
    assert ctl.damped_at - link.keys_at <= robot.POLL_S + 1e-9
    assert_damping(policy.cfg, link.sent[-1])
    assert any("DAMPING" in m for m in said)


def test_ctrl_c_damps_before_exiting(policy):
    ctl, link, clock, said = controller(policy)
    clock.interrupt_at = clock.t + 3.4
    assert ctl.run(seconds=5.0) == 130 and ctl.damped_because == "Ctrl-C"
    after = [s for s in link.sent if s[0] >= ctl.damped_at]
    assert len(after) > 10 and after[-1][0] - after[0][0] >= robot.DAMP_HOLD_S - 0.01  # damping, held
    for s in after:
        assert_damping(policy.cfg, s)


def test_an_unexpected_error_damps_then_raises(policy, monkeypatch):
    ctl, link, clock, said = controller(policy)
    monkeypatch.setattr(policy, "act", lambda obs: (_ for _ in ()).throw(RuntimeError("onnxruntime broke")))
    with pytest.raises(RuntimeError, match="onnxruntime broke"):
        ctl.run(seconds=2.0)
    assert ctl.damped_because == "RuntimeError: onnxruntime broke"
    assert_damping(policy.cfg, link.sent[-1])


def test_no_first_state_within_2_s_is_an_error_and_damps(policy):
    ctl, link, clock, said = controller(policy)
    link.read = lambda: None
    assert ctl.run(seconds=1.0) == 3 and "no LowState on rt/lowstate within 2 s" in ctl.damped_because
    assert link.sent and all((s[2] == 0).all() for s in link.sent)  # only damping was ever sent


def test_dry_run_reads_the_state_prints_commands_and_sends_nothing(policy):
    ctl, link, clock, said = controller(policy)
    assert ctl.run(dry_run=3) == 0
    assert link.sent == []
    text = "\n".join(said)
    assert "nothing is sent" in text and "stand-up command 3" in text and "policy on this state" in text
    # a fault in a dry run: still nothing sent
    ctl, link, clock, said = controller(policy)
    link.faults[clock.t] = lambda s: s["q"].__setitem__(0, 9.0)
    assert ctl.run(dry_run=3) == 3 and link.sent == []


def test_motor_slots_follow_sdk_motor_index():
    cfg = json.loads((BLIND / "deploy.json").read_text())
    assert go2_link.motor_slots(cfg).tolist() == list(range(12))  # the committed exports: SDK order = ours
    from vs_paper import go2_dds

    assert tuple(cfg["joint_order"]) == go2_dds.MOTOR_ORDER
    cfg["sdk_motor_index"] = dict(cfg["sdk_motor_index"], FR_hip=3, FL_hip=0)
    assert go2_link.motor_slots(cfg)[:4].tolist() == [3, 1, 2, 0]
    cfg["sdk_motor_index"] = dict(cfg["sdk_motor_index"], FL_hip=3)  # two joints on one motor
    with pytest.raises(ValueError, match="not a permutation"):
        go2_link.motor_slots(cfg)


def test_sticks_to_command():
    lim = {"vx": [-1.0, 1.5], "vy": [-0.5, 0.5], "yaw_rate": [-1.0, 1.0]}
    np.testing.assert_allclose(robot.command_from_sticks(0.0, 0.5, 0.0, lim), [0.75, 0, 0])
    np.testing.assert_allclose(robot.command_from_sticks(0.0, -0.5, 0.0, lim), [-0.5, 0, 0])
    np.testing.assert_allclose(robot.command_from_sticks(1.0, 0.0, -1.0, lim), [0, -0.5, 1.0])  # right, turn left
    np.testing.assert_allclose(robot.command_from_sticks(0.04, 3.0, float("nan"), lim), [1.5, 0, 0])


def test_signature_tells_new_readings_from_repeats():
    s = {"q": np.zeros(12), "dq": np.zeros(12), "quat": np.array([1.0, 0, 0, 0]), "gyro": np.zeros(3),
         "acc": np.zeros(3), "tau": np.zeros(12), "tick": 5}
    a = robot.signature(s)
    assert robot.signature(dict(s)) == a
    assert robot.signature(dict(s, tick=6)) != a
    g = s["gyro"].copy()
    g[2] = 1e-6
    assert robot.signature(dict(s, gyro=g)) != a


def test_a_fall_after_the_hand_over_damps(policy):
    ctl, link, clock, said = controller(policy)
    on_side = np.array([np.cos(0.7), np.sin(0.7), 0.0, 0.0])  # rolled 80 degrees
    link.faults[clock.t + 1.0] = lambda s: s.__setitem__("quat", on_side)  # during the stand-up: not yet
    assert ctl.run(seconds=2.0) == 3 and "fallen" in ctl.damped_because
    assert ctl.damped_at >= ctl.log["t"][0] + standup_s(policy.cfg) - 1e-9


def test_the_loop_sends_every_poll_between_its_ticks(policy):
    """Unitree's examples write a LowCmd every 2 ms; between two 20 ms ticks the loop re-sends the tick's."""
    ctl, link, clock, said = controller(policy)
    assert ctl.run(seconds=0.2) == 0
    ticks = np.array(ctl.log["sent"])
    sent = [s for s in link.sent if ticks[0] <= s[0] < ticks[-1]]
    gaps = np.diff([s[0] for s in sent])
    assert gaps.max() <= robot.POLL_S + 1e-3 and len(sent) >= 0.8 * (ticks[-1] - ticks[0]) / robot.POLL_S
    for k, t in enumerate(ticks[:-1]):  # every send up to the next tick repeats tick k's command
        for s in sent:
            if t <= s[0] < ticks[k + 1]:
                np.testing.assert_array_equal(s[1], ctl.log["q_des"][k])
                np.testing.assert_array_equal(s[2], ctl.log["kp"][k])


def test_another_writer_of_lowcmd_is_refused_before_anything_is_sent(policy):
    other = "participant 0110aaaa-..., type unitree_go::msg::dds_::LowCmd_"
    for announced_after in (0.0, 0.8 * robot.DISCOVERY_S):  # there at once, or found by discovery a bit later
        for dry_run in (0, 3):
            ctl, link, clock, said = controller(policy)
            link.writers[clock.t + announced_after] = other
            assert ctl.run(seconds=1.0, dry_run=dry_run) == 2, ctl.damped_because
            assert ctl.damped_because.startswith("refused: something else writes rt/lowcmd") and other in \
                ctl.damped_because
            assert link.sent == [] and ctl.log["t"] == []  # no stand-up, not even damping


def test_a_second_writer_of_lowcmd_during_the_run_damps(policy):
    ctl, link, clock, said = controller(policy)
    link.writers[clock.t + 4.0] = "participant 0110bbbb-..., type unitree_go::msg::dds_::LowCmd_"
    assert ctl.run(seconds=5.0) == 3
    assert ctl.damped_because.startswith("a second writer on rt/lowcmd (participant 0110bbbb")
    (announced,) = link.writers
    assert announced <= ctl.damped_at <= announced + robot.WRITERS_EVERY_S + 2 * robot.POLL_S
    assert_damping(policy.cfg, link.sent[-1])


def _set(cfg, field, value):
    *path, last = field.split(".")
    for p in path:
        cfg = cfg[p]
    if value is DELETE:
        del cfg[last]
    else:
        cfg[last] = value


DELETE = object()
MALFORMED = [  # (field, value): deploy.json with that one field changed
    ("action.stiffness.kp_range", DELETE), ("action.stiffness.kp_range", [40.0, 10.0]),
    ("action.stiffness.kp_range", ["10", 40.0]), ("action.stiffness.kp_range", [10.0, float("nan")]),
    ("action.stiffness.p_gain", -20.0), ("action.stiffness.kind", "springy"),
    ("action.stiffness.membership", [[1.0] * 11]), ("action.target_scale", [0.25] * 11),
    ("control_dt", 0), ("control_dt", "0.02"), ("start.standup.kd", 0.0), ("start.standup", DELETE),
    ("start.standup.duration_s", None), ("command_limits.vx", [1.0, -1.0]), ("command_limits.yaw_rate", [0.2, 1.0]),
    ("hard_joint_limits", [[-1.0, 1.0]] * 11), ("soft_joint_limits", DELETE), ("default_joint_pos", [0.0] * 11 + ["x"]),
    ("joint_order", ["FR_hip"] * 12), ("sdk_motor_index.RL_calf", DELETE), ("observation.blind", "yes"),
    ("hardware_ready", "true"), ("command_deadband", DELETE), ("command_deadband.speed_mps", -0.1),
    ("command_deadband.yaw_rate", "0.1"),
]


@pytest.mark.parametrize("field,value", MALFORMED, ids=[f"{f}={'deleted' if v is DELETE else v}" for f, v in MALFORMED])
def test_a_malformed_deploy_json_field_is_one_line_naming_the_file_and_the_field(tmp_path, capsys, monkeypatch,
                                                                                field, value):
    d = tmp_path / "exp"
    shutil.copytree(BLIND, d)
    cfg = json.loads((d / "deploy.json").read_text())
    _set(cfg, field, value)
    (d / "deploy.json").write_text(json.dumps(cfg))
    monkeypatch.setattr(robot, "Go2Link", lambda *a, **k: pytest.fail("reached the robot"))
    assert robot.main([str(d), "--net", "lo"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(d / "deploy.json") in lines[0] and field.split(".")[-1] in lines[0], lines


def test_a_reversed_kp_range_on_the_command_line_is_rc_2_and_one_line(tmp_path):
    import subprocess
    import sys

    d = tmp_path / "exp"
    shutil.copytree(BLIND, d)
    cfg = json.loads((d / "deploy.json").read_text())
    cfg["action"]["stiffness"]["kp_range"] = cfg["action"]["stiffness"]["kp_range"][::-1]
    (d / "deploy.json").write_text(json.dumps(cfg))
    r = subprocess.run([sys.executable, "-m", "vs_paper.robot", str(d), "--net", "lo"], capture_output=True, text=True,
                       cwd=ROOT, env={**__import__("os").environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and "action.stiffness.kp_range" in r.stderr and "reversed" in r.stderr, r.stderr


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_damp_before_exiting(monkeypatch, sig):
    """main() turns SIGTERM and SIGHUP (a closed terminal or ssh session) into Ctrl-C, which damps:
    left at their default, either would end the process with the robot holding its last command."""
    import functools
    import os
    import signal

    clock = Clock()
    links = []

    def link(net, cfg, odometry, write):
        links.append(FakeGo2(clock, cfg["default_joint_pos"]))
        real_read = links[0].read

        def read():  # the signal arrives during the policy, 4 s after the start
            if clock.t >= 104.0 and not links[0].signalled:
                links[0].signalled = True
                os.kill(os.getpid(), getattr(signal, sig))
            return real_read()
        links[0].signalled, links[0].read = False, read
        return links[0]

    monkeypatch.setattr(robot, "Go2Link", link)
    monkeypatch.setattr(robot, "Controller", functools.partial(robot.Controller, clock=clock.now, sleep=clock.sleep))
    def unhandled(*_):  # what runs if main() did not take the signal over (instead of the default: death)
        raise RuntimeError(f"{sig} reached the handler main() should have replaced")

    before = signal.signal(getattr(signal, sig), unhandled)
    try:
        assert robot.main([str(BLIND), "--net", "lo", "--seconds", "10"]) == 130
        assert signal.getsignal(getattr(signal, sig)) is unhandled  # main() restored what it found
    finally:
        signal.signal(getattr(signal, sig), before)
    after = [s for s in links[0].sent if s[0] >= 104.0]
    assert after and after[-1][0] - after[0][0] >= robot.DAMP_HOLD_S - 0.01
    assert_damping(deploy.read_deploy_json(BLIND), after[-1])
